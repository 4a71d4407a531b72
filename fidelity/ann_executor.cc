#include "sddpg/fidelity/ann_executor.h"

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace sddpg::fidelity {

using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ColMajorMatrix = Eigen::MatrixXf;

struct AnnExecutor::State {
  struct Layer {
    RowMajorMatrix weights;  // out x in
    Eigen::VectorXf bias;
    ir::Activation activation;
  };
  std::vector<Layer> layers;
  int num_inputs = 0;
  // Buffers reused by Run (sized at Create) and RunBatch (grown on demand).
  std::vector<Eigen::VectorXf> activations;
  std::vector<ColMajorMatrix> batch_activations;
};

namespace {

template <typename Derived>
void Activate(Eigen::MatrixBase<Derived>& x, ir::Activation activation) {
  switch (activation) {
    case ir::Activation::kRelu:
      x = x.cwiseMax(0.0f);
      break;
    case ir::Activation::kSigmoid:
      x = (1.0f / (1.0f + (-x.array()).exp())).matrix();
      break;
    case ir::Activation::kTanh:
      x = x.array().tanh().matrix();
      break;
    case ir::Activation::kIdentity:
      break;
  }
}

}  // namespace

StatusOr<AnnExecutor> AnnExecutor::Create(const ir::AnnModel& model) {
  RETURN_IF_ERROR(model.Validate());
  auto state = std::make_unique<State>();
  state->num_inputs = model.num_inputs;
  state->activations.emplace_back(model.num_inputs);
  for (const ir::AnnLayer& source : model.layers) {
    State::Layer layer;
    layer.weights = Eigen::Map<const RowMajorMatrix>(source.dense.weights.data(),
                                                     source.dense.outputs, source.dense.inputs);
    layer.bias = Eigen::Map<const Eigen::VectorXf>(source.dense.bias.data(), source.dense.outputs);
    layer.activation = source.activation;
    state->activations.emplace_back(source.dense.outputs);
    state->layers.push_back(std::move(layer));
  }
  state->batch_activations.resize(state->activations.size());
  return AnnExecutor(std::move(state));
}

AnnExecutor::AnnExecutor(std::unique_ptr<State> state) : state_(std::move(state)) {}
AnnExecutor::AnnExecutor(AnnExecutor&&) noexcept = default;
AnnExecutor& AnnExecutor::operator=(AnnExecutor&&) noexcept = default;
AnnExecutor::~AnnExecutor() = default;

int AnnExecutor::num_inputs() const { return state_->num_inputs; }
int AnnExecutor::num_outputs() const { return static_cast<int>(state_->layers.back().bias.size()); }

Status AnnExecutor::Run(std::span<const float> input, std::span<float> output) {
  State& s = *state_;
  if (input.size() != static_cast<std::size_t>(s.num_inputs) ||
      output.size() != static_cast<std::size_t>(num_outputs())) {
    return InvalidArgumentError("ANN run needs " + std::to_string(s.num_inputs) + " inputs and " +
                                std::to_string(num_outputs()) + " outputs");
  }
  s.activations[0] = Eigen::Map<const Eigen::VectorXf>(input.data(), s.num_inputs);
  for (std::size_t k = 0; k < s.layers.size(); ++k) {
    Eigen::VectorXf& out = s.activations[k + 1];
    out.noalias() = s.layers[k].weights * s.activations[k];
    out += s.layers[k].bias;
    Activate(out, s.layers[k].activation);
  }
  Eigen::Map<Eigen::VectorXf>(output.data(), num_outputs()) = s.activations.back();
  return OkStatus();
}

Status AnnExecutor::RunBatch(std::span<const float> inputs, int batch, std::span<float> outputs) {
  State& s = *state_;
  if (batch < 1 || inputs.size() != static_cast<std::size_t>(batch) * s.num_inputs ||
      outputs.size() != static_cast<std::size_t>(batch) * num_outputs()) {
    return InvalidArgumentError("ANN batch needs batch x " + std::to_string(s.num_inputs) +
                                " inputs and batch x " + std::to_string(num_outputs()) +
                                " outputs");
  }
  // Columns are samples, so each layer is one matrix product.
  s.batch_activations[0] = Eigen::Map<const ColMajorMatrix>(inputs.data(), s.num_inputs, batch);
  for (std::size_t k = 0; k < s.layers.size(); ++k) {
    ColMajorMatrix& out = s.batch_activations[k + 1];
    out.noalias() = s.layers[k].weights * s.batch_activations[k];
    out.colwise() += s.layers[k].bias;
    Activate(out, s.layers[k].activation);
  }
  Eigen::Map<ColMajorMatrix>(outputs.data(), num_outputs(), batch) = s.batch_activations.back();
  return OkStatus();
}

}  // namespace sddpg::fidelity
