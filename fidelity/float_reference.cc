#include "sddpg/fidelity/float_reference.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cstring>
#include <span>
#include <vector>

#include "sddpg/loihi_model/chip.h"

// The vector type crosses no ABI boundary (AddColumns takes pointers); GCC
// notes the ABI of vector arguments would differ under other -m flags.
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace sddpg::fidelity {

using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

// W o for a 0/1 vector o, as the sum of the columns of the sources that
// spiked, added one at a time in increasing source order. Spikes are sparse
// (a convolution layer of the NIR CNN fires a few percent of 4096 sources a
// step), so this costs a fraction of the dense product, and the order of the
// float additions is defined here rather than by the matrix library's
// blocking (which differs between SIMD targets), so x86 and arm64 agree.
//
// GCC vector types, multi-versioned on x86-64 (AVX-512, AVX2, baseline
// SSE2), rather than Eigen's packets, which are fixed at compile time (SSE2
// in the default build, which has no -march): each element's sum is the
// same sequence of float additions at every vector width, so every clone
// gives the same bits. Each block of 16 rows is summed in a register over
// all spiking sources. It is most of `sddpgc verify`'s time.
typedef float Float16 __attribute__((vector_size(64)));

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void AddColumns(const float* __restrict weights, std::size_t rows, const int* spiking,
                std::size_t count, float* __restrict sum) {
  constexpr std::size_t kWidth = sizeof(Float16) / sizeof(float);
  // Always inlined, also in Debug builds: an out-of-line lambda is not
  // multi-versioned, and would return the 64-byte vector by the baseline
  // ABI (memory) to a clone compiled for AVX-512 (registers).
  auto load = [&](std::size_t k, std::size_t r) __attribute__((always_inline)) {
    Float16 w;
    std::memcpy(&w, weights + static_cast<std::size_t>(spiking[k]) * rows + r, sizeof(w));
    return w;
  };
  std::size_t r = 0;
  // Four blocks at a time: four independent chains of additions hide the
  // latency of each.
  for (; r + 4 * kWidth <= rows; r += 4 * kWidth) {
    Float16 a0 = {}, a1 = {}, a2 = {}, a3 = {};
    for (std::size_t k = 0; k < count; ++k) {
      a0 += load(k, r);
      a1 += load(k, r + kWidth);
      a2 += load(k, r + 2 * kWidth);
      a3 += load(k, r + 3 * kWidth);
    }
    std::memcpy(sum + r, &a0, sizeof(a0));
    std::memcpy(sum + r + kWidth, &a1, sizeof(a1));
    std::memcpy(sum + r + 2 * kWidth, &a2, sizeof(a2));
    std::memcpy(sum + r + 3 * kWidth, &a3, sizeof(a3));
  }
  for (; r + kWidth <= rows; r += kWidth) {
    Float16 acc = {};
    for (std::size_t k = 0; k < count; ++k) acc += load(k, r);
    std::memcpy(sum + r, &acc, sizeof(acc));
  }
  for (; r < rows; ++r) {
    float acc = 0.0f;
    for (std::size_t k = 0; k < count; ++k) {
      acc += weights[static_cast<std::size_t>(spiking[k]) * rows + r];
    }
    sum[r] = acc;
  }
}

void SumSpikingColumns(const Eigen::MatrixXf& weights, std::span<const int> spiking,
                       Eigen::VectorXf* sum) {
  AddColumns(weights.data(), static_cast<std::size_t>(weights.rows()), spiking.data(),
             spiking.size(), sum->data());
}

// The indices of the non-zero entries of a 0/1 vector, in increasing order.
// Without a branch: a third of the neurons spike, at random, which a branch
// predictor cannot follow.
std::span<const int> Spiking(const Eigen::VectorXf& spikes, std::vector<int>* indices) {
  std::size_t n = 0;
  int* out = indices->data();
  for (Eigen::Index i = 0; i < spikes.size(); ++i) {
    out[n] = static_cast<int>(i);
    n += spikes[i] != 0.0f ? 1 : 0;
  }
  return {indices->data(), n};
}

}  // namespace

struct FloatReferenceExecutor::State {
  struct Layer {
    Eigen::MatrixXf weights;    // outputs x inputs, column-major: a source's weights contiguous
    Eigen::MatrixXf recurrent;  // outputs x outputs; 0 x 0 for a feed-forward layer
    Eigen::VectorXf bias;
    ir::LifParams neuron;
    Eigen::VectorXf current, voltage, spikes;
    Eigen::VectorXf input_sum;        // W o_prev(t), then W_rec o(t-1)
    std::vector<int> spiking_inputs;  // scratch: indices, sized for the wider source
    // Synaptic delays (ir::DenseLayer::delays): `weights` holds the delay-0
    // part, delayed[j] the weights of delay delay_values[j] (ascending), and
    // history[t mod history.size()] the layer's input of step t.
    std::vector<int> delay_values;
    std::vector<Eigen::MatrixXf> delayed;
    std::vector<int> bias_delays;  // per output, empty without delays
    std::vector<Eigen::VectorXf> history;
    Eigen::VectorXf bias_now;
  };
  std::vector<Layer> layers;
  Eigen::VectorXf input;
  int num_inputs = 0;
  int timesteps = 0;
};

StatusOr<FloatReferenceExecutor> FloatReferenceExecutor::Create(const ir::SanModel& model) {
  RETURN_IF_ERROR(model.Validate());
  auto state = std::make_unique<State>();
  state->num_inputs = model.num_inputs;
  state->timesteps = model.timesteps;
  state->input.resize(model.num_inputs);
  for (const ir::SanLayer& source : model.layers) {
    State::Layer layer;
    layer.weights = Eigen::Map<const RowMajorMatrix>(source.dense.weights.data(),
                                                     source.dense.outputs, source.dense.inputs);
    layer.bias = Eigen::Map<const Eigen::VectorXf>(source.dense.bias.data(), source.dense.outputs);
    if (source.recurrent.has_value()) {
      layer.recurrent = Eigen::Map<const RowMajorMatrix>(
          source.recurrent->weights.data(), source.dense.outputs, source.dense.outputs);
    }
    if (source.dense.HasDelays()) {
      const ir::DenseLayer& d = source.dense;
      std::vector<bool> used(loihi::kMaxSynapticDelay + 1, false);
      for (std::uint8_t v : d.delays) used[v] = true;
      for (int v = 1; v <= loihi::kMaxSynapticDelay; ++v) {
        if (!used[static_cast<std::size_t>(v)]) continue;
        Eigen::MatrixXf part = Eigen::MatrixXf::Zero(d.outputs, d.inputs);
        for (int o = 0; o < d.outputs; ++o) {
          for (int i = 0; i < d.inputs; ++i) {
            if (d.Delay(o, i) != v) continue;
            part(o, i) = d.Weight(o, i);
            layer.weights(o, i) = 0.0f;
          }
        }
        layer.delay_values.push_back(v);
        layer.delayed.push_back(std::move(part));
      }
      layer.bias_delays.assign(d.bias_delays.begin(), d.bias_delays.end());
      layer.history.assign(static_cast<std::size_t>(d.MaxDelay() + 1),
                           Eigen::VectorXf::Zero(d.inputs));
      layer.bias_now.resize(d.outputs);
    }
    layer.neuron = source.neuron;
    layer.current.resize(source.dense.outputs);
    layer.voltage.resize(source.dense.outputs);
    layer.spikes.resize(source.dense.outputs);
    layer.input_sum.resize(source.dense.outputs);
    layer.spiking_inputs.resize(
        static_cast<std::size_t>(std::max(source.dense.inputs, source.dense.outputs)));
    state->layers.push_back(std::move(layer));
  }
  return FloatReferenceExecutor(std::move(state));
}

FloatReferenceExecutor::FloatReferenceExecutor(std::unique_ptr<State> state)
    : state_(std::move(state)) {}
FloatReferenceExecutor::FloatReferenceExecutor(FloatReferenceExecutor&&) noexcept = default;
FloatReferenceExecutor& FloatReferenceExecutor::operator=(FloatReferenceExecutor&&) noexcept =
    default;
FloatReferenceExecutor::~FloatReferenceExecutor() = default;

int FloatReferenceExecutor::num_inputs() const { return state_->num_inputs; }
int FloatReferenceExecutor::num_layers() const { return static_cast<int>(state_->layers.size()); }
int FloatReferenceExecutor::timesteps() const { return state_->timesteps; }

Status FloatReferenceExecutor::Run(std::span<const std::uint8_t> input_spikes, int timesteps,
                                   FloatInference* out) {
  State& s = *state_;
  if (timesteps < 1) {
    return InvalidArgumentError("timesteps " + std::to_string(timesteps) + ", expected >= 1");
  }
  const std::size_t expected = static_cast<std::size_t>(timesteps) * s.num_inputs;
  if (input_spikes.size() != expected) {
    return InvalidArgumentError("input spikes hold " + std::to_string(input_spikes.size()) +
                                " values, expected T x inputs = " + std::to_string(timesteps) +
                                " x " + std::to_string(s.num_inputs));
  }
  out->neuron_spike_counts.resize(s.layers.size());
  for (std::size_t k = 0; k < s.layers.size(); ++k) {
    State::Layer& layer = s.layers[k];
    layer.current.setZero();
    layer.voltage.setZero();
    layer.spikes.setZero();
    for (Eigen::VectorXf& h : layer.history) h.setZero();
    out->neuron_spike_counts[k].assign(layer.bias.size(), 0);
  }
  out->output_trace.resize(static_cast<std::size_t>(timesteps) *
                           static_cast<std::size_t>(s.layers.back().bias.size()));
  out->output_voltage.resize(s.layers.back().neuron.readout ? out->output_trace.size() : 0);
  for (int t = 0; t < timesteps; ++t) {
    for (int i = 0; i < s.num_inputs; ++i) {
      const std::uint8_t spike = input_spikes[static_cast<std::size_t>(t) * s.num_inputs + i];
      if (spike > 1) {
        return InvalidArgumentError("input spike at step " + std::to_string(t + 1) + ", input " +
                                    std::to_string(i) + " is " + std::to_string(spike) +
                                    ", expected 0 or 1");
      }
      s.input[i] = static_cast<float>(spike);
    }
    const Eigen::VectorXf* previous = &s.input;
    for (std::size_t k = 0; k < s.layers.size(); ++k) {
      State::Layer& layer = s.layers[k];
      layer.current = layer.neuron.current_decay * layer.current;
      SumSpikingColumns(layer.weights, Spiking(*previous, &layer.spiking_inputs), &layer.input_sum);
      layer.current += layer.input_sum;
      // layer.spikes still holds o(t-1): the recurrent term.
      if (layer.recurrent.size() > 0) {
        SumSpikingColumns(layer.recurrent, Spiking(layer.spikes, &layer.spiking_inputs),
                          &layer.input_sum);
        layer.current += layer.input_sum;
      }
      if (layer.history.empty()) {
        layer.current += layer.bias;
      } else {
        // A weight of delay d reads the input of step t - d (0 before step
        // 1), each delay's columns summed after the undelayed ones, in
        // ascending delay; a delayed bias starts at step 1 + d.
        const auto slots = static_cast<int>(layer.history.size());
        layer.history[static_cast<std::size_t>(t % slots)] = *previous;
        for (std::size_t j = 0; j < layer.delay_values.size(); ++j) {
          const int d = layer.delay_values[j];
          if (t < d) continue;
          SumSpikingColumns(layer.delayed[j],
                            Spiking(layer.history[static_cast<std::size_t>((t - d) % slots)],
                                    &layer.spiking_inputs),
                            &layer.input_sum);
          layer.current += layer.input_sum;
        }
        for (Eigen::Index n = 0; n < layer.bias.size(); ++n) {
          layer.bias_now[n] =
              t >= layer.bias_delays[static_cast<std::size_t>(n)] ? layer.bias[n] : 0.0f;
        }
        layer.current += layer.bias_now;
      }
      if (layer.neuron.reset_subtracts) {
        // snnTorch's subtractive reset: the threshold comes off v, undecayed,
        // at the step after the spike.
        layer.voltage = (layer.neuron.voltage_decay * layer.voltage.array() -
                         layer.neuron.threshold * layer.spikes.array())
                            .matrix() +
                        layer.current;
      } else {
        // (1 - o(t-1)) is the reset: a neuron that spiked starts again from c(t).
        layer.voltage =
            (layer.neuron.voltage_decay * layer.voltage.array() * (1.0f - layer.spikes.array()))
                .matrix() +
            layer.current;
      }
      std::vector<int>& counts = out->neuron_spike_counts[k];
      if (layer.neuron.readout) {
        // Never spikes (layer.spikes stays 0, so no reset): v is the output.
        const std::size_t row = static_cast<std::size_t>(t) * layer.voltage.size();
        for (Eigen::Index n = 0; n < layer.voltage.size(); ++n) {
          out->output_voltage[row + static_cast<std::size_t>(n)] = layer.voltage[n];
          out->output_trace[row + static_cast<std::size_t>(n)] = 0;
        }
        continue;
      }
      for (Eigen::Index n = 0; n < layer.voltage.size(); ++n) {
        const bool fire = layer.voltage[n] > layer.neuron.threshold;
        layer.spikes[n] = fire ? 1.0f : 0.0f;
        counts[static_cast<std::size_t>(n)] += fire ? 1 : 0;
      }
      if (k + 1 == s.layers.size()) {
        for (Eigen::Index n = 0; n < layer.spikes.size(); ++n) {
          out->output_trace[static_cast<std::size_t>(t * layer.spikes.size() + n)] =
              layer.spikes[n] != 0.0f ? 1 : 0;
        }
      }
      previous = &layer.spikes;
    }
  }
  return OkStatus();
}

}  // namespace sddpg::fidelity
