// The networks of SDDPG co-learning (SDDPG.md 1 and 5) with their backward
// passes: the deep critic, the spiking actor (SAN) trained with the extended
// spatio-temporal backpropagation (STBP) of Tang et al. (IROS 2020), and the
// plain DDPG actor (ReLU hidden layers, sigmoid output) of the baseline.
//
// Every network owns one flat parameter vector and one gradient vector of the
// same layout (per layer: weights (out x in, row-major, as the SDDPG pickles
// store them), then bias), so that Adam, the soft target update and the
// checkpoint files treat all of them alike. Activations are column-major
// (features x batch) and the per-batch workspaces are kept between calls, so
// a training step allocates nothing once the batch size is fixed.
#ifndef SDDPG_TRAINER_NETWORKS_H_
#define SDDPG_TRAINER_NETWORKS_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Dense>

#include "sddpg/base/random.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::trainer {

using Matrix = Eigen::MatrixXf;
using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct LayerSlot {
  int inputs = 0;
  int outputs = 0;
  std::size_t weight_offset = 0;  // outputs * inputs floats, row-major
  std::size_t bias_offset = 0;    // outputs floats
};

// Where each dense layer's weights and bias live in a flat parameter vector.
class ParameterLayout {
 public:
  void AddLayer(int inputs, int outputs);
  const std::vector<LayerSlot>& layers() const { return layers_; }
  std::size_t size() const { return size_; }

  Eigen::Map<RowMatrix> Weights(std::span<float> values, int layer) const;
  Eigen::Map<const RowMatrix> Weights(std::span<const float> values, int layer) const;
  Eigen::Map<Eigen::VectorXf> Bias(std::span<float> values, int layer) const;
  Eigen::Map<const Eigen::VectorXf> Bias(std::span<const float> values, int layer) const;

 private:
  std::vector<LayerSlot> layers_;
  std::size_t size_ = 0;
};

// PyTorch's nn.Linear default (the reference never changed it): weights and
// biases uniform in [-1/sqrt(inputs), 1/sqrt(inputs)).
void InitializeLikeTorchLinear(const ParameterLayout& layout, std::span<float> values,
                               Xoshiro256& rng);

// Critic of SDDPG.md 5: state -> hidden ReLU -> [hidden, action] -> hidden
// ReLU -> hidden ReLU -> Q. The action enters the second layer.
struct CriticConfig {
  int state_dim = 22;
  int action_dim = 2;
  int hidden = 512;
};

class Critic {
 public:
  explicit Critic(const CriticConfig& config);

  // states: state_dim x B, actions: action_dim x B -> q: 1 x B.
  void Forward(const Matrix& states, const Matrix& actions, Matrix* q);
  // After Forward on the same batch: dL/dq (1 x B) -> dL/dactions
  // (action_dim x B). With accumulate_parameter_gradients the parameter
  // gradients are ADDED to grads() (call ZeroGradients first).
  void Backward(const Matrix& dq, bool accumulate_parameter_gradients, Matrix* dactions);
  void ZeroGradients();

  const CriticConfig& config() const { return config_; }
  const ParameterLayout& layout() const { return layout_; }
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }
  std::vector<float>& grads() { return grads_; }

 private:
  CriticConfig config_;
  ParameterLayout layout_;
  std::vector<float> params_, grads_;
  // Workspaces of the last Forward.
  Matrix states_, h1_, in2_, h2_, h3_;
  Matrix d3_, d2_, din2_, d1_;
};

// The SAN of SDDPG.md 1: two-state current-based LIF neurons, all states zero
// at the start of every forward pass, propagation through all layers within a
// timestep, action = output spike count / T.
struct SanConfig {
  int inputs = 24;
  std::vector<int> hidden = {256, 256, 256};
  int outputs = 2;
  int timesteps = 5;
  ir::LifParams neuron;
  // Rectangular pseudo-gradient z(v) = a1 if |v - V_th| < a2 else 0.
  float pseudo_grad_amplitude = 1.0f;  // a1
  float pseudo_grad_window = 0.5f;     // a2
};

class SanActor {
 public:
  explicit SanActor(const SanConfig& config);

  // input_spikes: inputs x (T * B), column t * B + b holds sample b's input
  // spikes (0 or 1) at timestep t. actions: outputs x B.
  void Forward(const Matrix& input_spikes, int batch, Matrix* actions);
  // After Forward: dL/dactions (outputs x B) -> parameter gradients ADDED to
  // grads(). Extended STBP: the pseudo-gradient replaces do/dv; the error
  // flows back through c and v over all T steps, including the reset term
  // (1 - o(t-1)) of the voltage, whose spike is not detached (as the
  // reference's PseudoSpikeRect autograd graph does); weight and bias
  // gradients are summed over time.
  void Backward(const Matrix& dactions);
  void ZeroGradients();

  const SanConfig& config() const { return config_; }
  const ParameterLayout& layout() const { return layout_; }
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }
  std::vector<float>& grads() { return grads_; }
  // Spikes of layer k (0 = first hidden layer) from the last Forward,
  // outputs_k x (T * B).
  const Matrix& spikes(int layer) const { return spikes_[layer]; }

 private:
  SanConfig config_;
  ParameterLayout layout_;
  std::vector<float> params_, grads_;
  int batch_ = 0;
  const Matrix* input_spikes_ = nullptr;
  // Per layer, all timesteps: voltage and spikes (out x T*B).
  std::vector<Matrix> volts_, spikes_;
  std::vector<Matrix> drive_;  // W o + b, then reused as dL/dc in Backward
  Matrix current_, volt_prev_, dvolt_next_, dcurrent_next_, dspike_;
  Matrix upstream_;
};

// The plain DDPG actor: ReLU hidden layers, sigmoid outputs.
struct DdpgActorConfig {
  int inputs = 22;
  std::vector<int> hidden = {256, 256, 256};
  int outputs = 2;
};

class DdpgActor {
 public:
  explicit DdpgActor(const DdpgActorConfig& config);
  // states: inputs x B -> actions: outputs x B.
  void Forward(const Matrix& states, Matrix* actions);
  void Backward(const Matrix& dactions);
  void ZeroGradients();

  const DdpgActorConfig& config() const { return config_; }
  const ParameterLayout& layout() const { return layout_; }
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }
  std::vector<float>& grads() { return grads_; }

 private:
  DdpgActorConfig config_;
  ParameterLayout layout_;
  std::vector<float> params_, grads_;
  Matrix states_;
  std::vector<Matrix> activations_;  // after each layer's nonlinearity
  Matrix delta_, delta_below_;
};

// Adam (Kingma and Ba, 2015) with PyTorch's defaults and bias correction.
struct AdamConfig {
  float learning_rate = 1e-4f;
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float epsilon = 1e-8f;
};

class Adam {
 public:
  Adam(const AdamConfig& config, std::size_t size);
  void Step(std::span<float> params, std::span<const float> grads);

  const AdamConfig& config() const { return config_; }
  std::int64_t steps() const { return steps_; }
  std::vector<float>& first_moment() { return m_; }
  std::vector<float>& second_moment() { return v_; }
  const std::vector<float>& first_moment() const { return m_; }
  const std::vector<float>& second_moment() const { return v_; }
  void set_steps(std::int64_t steps) { steps_ = steps; }

 private:
  AdamConfig config_;
  std::vector<float> m_, v_;
  std::int64_t steps_ = 0;
};

// target <- tau * source + (1 - tau) * target.
void SoftUpdate(std::span<const float> source, float tau, std::span<float> target);

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_NETWORKS_H_
