#include "sddpg/fidelity/dequantize.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace sddpg::fidelity {
namespace {

Status CheckLayers(const ir::SanModel& source, std::span<const ir::QuantizedLayer> layers) {
  RETURN_IF_ERROR(source.Validate());
  if (layers.size() != source.layers.size()) {
    return InvalidArgumentError("quantized model has " + std::to_string(layers.size()) +
                                " layers, expected the source's " +
                                std::to_string(source.layers.size()));
  }
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const ir::DenseLayer& d = source.layers[k].dense;
    const ir::QuantizedLayer& q = layers[k];
    const std::size_t outputs = static_cast<std::size_t>(d.outputs);
    if (q.weights.size() != d.weights.size() || q.bias.size() != outputs ||
        q.neuron_scale.size() != outputs || q.neuron_vth_mant.size() != outputs) {
      return InvalidArgumentError(
          "quantized layer " + std::to_string(k) +
          ": weights/bias/neuron_scale/neuron_vth_mant "
          "hold " +
          std::to_string(q.weights.size()) + "/" + std::to_string(q.bias.size()) + "/" +
          std::to_string(q.neuron_scale.size()) + "/" + std::to_string(q.neuron_vth_mant.size()) +
          " values, expected " + std::to_string(d.weights.size()) + "/" + std::to_string(outputs) +
          "/" + std::to_string(outputs) + "/" + std::to_string(outputs));
    }
    const std::size_t recurrent = source.layers[k].recurrent.has_value() ? outputs * outputs : 0;
    if (q.recurrent_weights.size() != recurrent) {
      return InvalidArgumentError("quantized layer " + std::to_string(k) + ": " +
                                  std::to_string(q.recurrent_weights.size()) +
                                  " recurrent weights, expected " + std::to_string(recurrent));
    }
    for (std::size_t n = 0; n < outputs; ++n) {
      if (!(q.neuron_scale[n] > 0) || !std::isfinite(q.neuron_scale[n])) {
        return InvalidArgumentError(
            "quantized layer " + std::to_string(k) + ": neuron " + std::to_string(n) + " scale " +
            std::to_string(q.neuron_scale[n]) + ", expected a finite value > 0");
      }
    }
  }
  return OkStatus();
}

// Whether every neuron of the layer has the same scale and mantissa, so that
// plain division by the scale already yields one threshold.
bool SharesOneThreshold(const ir::QuantizedLayer& q) {
  for (std::size_t n = 1; n < q.neuron_scale.size(); ++n) {
    if (q.neuron_scale[n] != q.neuron_scale[0] || q.neuron_vth_mant[n] != q.neuron_vth_mant[0]) {
      return false;
    }
  }
  return true;
}

}  // namespace

StatusOr<ir::SanModel> DequantizeModel(const ir::SanModel& source,
                                       std::span<const ir::QuantizedLayer> layers,
                                       DequantizeUnits units) {
  RETURN_IF_ERROR(CheckLayers(source, layers));
  ir::SanModel out = source;
  out.provenance.conversions.push_back(std::string("dequantized compiled integers (") +
                                       (units == DequantizeUnits::kBinary ? "binary" : "float") +
                                       " units)");
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const ir::QuantizedLayer& q = layers[k];
    ir::SanLayer& layer = out.layers[k];
    const int inputs = layer.dense.inputs;
    const int outputs = layer.dense.outputs;
    // Per neuron: the factor that takes an integer to the dequantized value.
    std::vector<double> factor(static_cast<std::size_t>(outputs));
    double threshold = 0;
    if (source.layers[k].neuron.readout) {
      // A read-out's output is v itself, so each neuron keeps its own scale
      // (no threshold to rescale to): float units, v_int / (s_n 2^6).
      for (int n = 0; n < outputs; ++n)
        factor[n] = 1.0 / q.neuron_scale[static_cast<std::size_t>(n)];
    } else if (SharesOneThreshold(q)) {
      const double scale = units == DequantizeUnits::kBinary
                               ? std::exp2(std::round(std::log2(q.neuron_scale[0])))
                               : q.neuron_scale[0];
      std::fill(factor.begin(), factor.end(), 1.0 / scale);
      threshold = q.neuron_vth_mant[0] / scale;
    } else {
      threshold = source.layers[k].neuron.threshold;
      for (int n = 0; n < outputs; ++n) {
        if (q.neuron_vth_mant[n] <= 0) {
          return InvalidArgumentError(
              "quantized layer " + std::to_string(k) + ": neuron " + std::to_string(n) +
              " has threshold mantissa " + std::to_string(q.neuron_vth_mant[n]) +
              "; rescaling to one layer threshold needs every mantissa > 0");
        }
        factor[n] = threshold / q.neuron_vth_mant[n];
      }
    }
    for (int n = 0; n < outputs; ++n) {
      for (int i = 0; i < inputs; ++i) {
        const std::size_t at = static_cast<std::size_t>(n) * inputs + i;
        layer.dense.weights[at] = static_cast<float>(q.weights[at] * factor[n]);
      }
      layer.dense.bias[n] = static_cast<float>(q.bias[n] * factor[n]);
      if (layer.recurrent.has_value()) {
        for (int i = 0; i < outputs; ++i) {
          const std::size_t at = static_cast<std::size_t>(n) * outputs + i;
          layer.recurrent->weights[at] = static_cast<float>(q.recurrent_weights[at] * factor[n]);
        }
      }
    }
    // Delays are whole steps: unchanged by dequantization.
    layer.dense.delays = q.delays;
    layer.dense.bias_delays = q.bias_delays;
    layer.neuron.threshold = static_cast<float>(threshold);
    layer.neuron.current_decay = static_cast<float>(q.report.effective_current_decay);
    layer.neuron.voltage_decay = static_cast<float>(q.report.effective_voltage_decay);
  }
  RETURN_IF_ERROR(out.Validate());
  return out;
}

// ------------------------------------------------------- integer reference

namespace {

// outputs x inputs weights (row n: target n) as synaptic inputs in q units,
// stored source-major (row i: source i's weight to every target).
std::vector<std::int32_t> SourceMajorSynapticInputs(std::span<const std::int32_t> weights,
                                                    int outputs, int inputs) {
  std::vector<std::int32_t> by_source(weights.size());
  for (int n = 0; n < outputs; ++n) {
    for (int i = 0; i < inputs; ++i) {
      by_source[static_cast<std::size_t>(i) * outputs + n] =
          loihi::SynapticInput(weights[static_cast<std::size_t>(n) * inputs + i], 0);
    }
  }
  return by_source;
}

// q += the source-major rows of the sources whose spike is non-zero.
void AddSpikingRows(std::span<const std::int32_t> by_source, int outputs,
                    std::span<const std::uint8_t> spikes, std::vector<int>* spiking,
                    std::vector<std::int64_t>* q) {
  std::size_t count = 0;
  for (std::size_t i = 0; i < spikes.size(); ++i) {
    if (spikes[i] != 0) (*spiking)[count++] = static_cast<int>(i);
  }
  std::int64_t* acc = q->data();
  for (std::size_t k = 0; k < count; ++k) {
    const std::int32_t* row = by_source.data() + static_cast<std::size_t>((*spiking)[k]) * outputs;
    for (int n = 0; n < outputs; ++n) acc[n] += row[n];
  }
}

}  // namespace

struct QuantizedReferenceExecutor::State {
  struct Layer {
    int inputs = 0, outputs = 0;
    // Source-major (inputs x outputs): a spike adds its source's row, so a
    // step costs the spikes' fan-out, not inputs x outputs (the sums are
    // integers: the order does not matter).
    std::vector<std::int32_t> weights;    // inputs x outputs, q units (w * 2^6)
    std::vector<std::int32_t> bias;       // q units
    std::vector<std::int32_t> recurrent;  // outputs (source) x outputs, q units; empty if none
    std::vector<int> spiking;             // scratch: indices of this step's spiking sources
    std::vector<loihi::StepParams> params;
    std::vector<std::int32_t> u, v;
    std::vector<std::uint8_t> refractory;
    std::vector<double> exact_u, exact_v;
    std::vector<std::uint8_t> spikes;
    std::vector<std::int64_t> q;
    // Synaptic delays (QuantizedLayer::delays; empty without), source-major
    // (inputs x outputs, as weights), the distinct values among them, and
    // the layer's last `slots` input vectors, row t mod slots for step t.
    std::vector<std::uint8_t> delays, bias_delays, history;
    std::vector<int> delay_values;
    int slots = 0;
  };
  std::vector<Layer> layers;
  DecayArithmetic decays = DecayArithmetic::kTruncating;
  int num_inputs = 0;
};

StatusOr<QuantizedReferenceExecutor> QuantizedReferenceExecutor::Create(
    const ir::SanModel& source, std::span<const ir::QuantizedLayer> layers,
    DecayArithmetic decays) {
  RETURN_IF_ERROR(CheckLayers(source, layers));
  auto state = std::make_unique<State>();
  state->decays = decays;
  state->num_inputs = source.num_inputs;
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const ir::QuantizedLayer& q = layers[k];
    State::Layer l;
    l.inputs = source.layers[k].dense.inputs;
    l.outputs = source.layers[k].dense.outputs;
    // Every stored weight has exponent 0 in the compiled program, so each
    // synapse adds SynapticInput(w, 0) = w * 2^6 to q; the bias neuron's
    // synapse does the same with the quantized bias.
    l.weights = SourceMajorSynapticInputs(q.weights, l.outputs, l.inputs);
    l.bias.resize(q.bias.size());
    for (std::size_t i = 0; i < q.bias.size(); ++i) l.bias[i] = loihi::SynapticInput(q.bias[i], 0);
    l.recurrent = SourceMajorSynapticInputs(q.recurrent_weights, l.outputs,
                                            q.recurrent_weights.empty() ? 0 : l.outputs);
    l.spiking.resize(static_cast<std::size_t>(std::max(l.inputs, l.outputs)));
    for (int n = 0; n < l.outputs; ++n) {
      loihi::CompartmentProfile profile;
      profile.decay_u = q.report.decay_u;
      profile.decay_v = q.report.decay_v;
      profile.vth_mant = q.neuron_vth_mant[n];
      if (source.layers[k].neuron.readout) {
        // The compiler's read-out cores (compile.cc): v saturates below vth.
        profile.neg_vm_limit = loihi::kReadoutNegVmLimit;
        profile.pos_vm_limit = loihi::kReadoutPosVmLimit;
      }
      auto params = loihi::MakeStepParams(profile);
      if (!params.ok()) {
        return params.status().WithContext("quantized layer " + std::to_string(k) + " neuron " +
                                           std::to_string(n));
      }
      l.params.push_back(*params);
    }
    if (!q.delays.empty()) {
      l.delays.resize(q.delays.size());
      for (int n = 0; n < l.outputs; ++n) {
        for (int i = 0; i < l.inputs; ++i) {
          l.delays[static_cast<std::size_t>(i) * l.outputs + n] =
              q.delays[static_cast<std::size_t>(n) * l.inputs + i];
        }
      }
      l.bias_delays = q.bias_delays;
      int largest = 0;
      for (std::uint8_t d : q.delays) {
        largest = std::max<int>(largest, d);
        if (std::find(l.delay_values.begin(), l.delay_values.end(), d) == l.delay_values.end()) {
          l.delay_values.push_back(d);
        }
      }
      for (std::uint8_t d : q.bias_delays) largest = std::max<int>(largest, d);
      l.slots = largest + 1;
      l.history.assign(static_cast<std::size_t>(l.slots) * l.inputs, 0);
    }
    const std::size_t n = static_cast<std::size_t>(l.outputs);
    l.u.resize(n);
    l.v.resize(n);
    l.refractory.resize(n);
    l.exact_u.resize(n);
    l.exact_v.resize(n);
    l.spikes.resize(n);
    l.q.resize(n);
    state->layers.push_back(std::move(l));
  }
  return QuantizedReferenceExecutor(std::move(state));
}

QuantizedReferenceExecutor::QuantizedReferenceExecutor(std::unique_ptr<State> state)
    : state_(std::move(state)) {}
QuantizedReferenceExecutor::QuantizedReferenceExecutor(QuantizedReferenceExecutor&&) noexcept =
    default;
QuantizedReferenceExecutor& QuantizedReferenceExecutor::operator=(
    QuantizedReferenceExecutor&&) noexcept = default;
QuantizedReferenceExecutor::~QuantizedReferenceExecutor() = default;

int QuantizedReferenceExecutor::num_inputs() const { return state_->num_inputs; }
int QuantizedReferenceExecutor::num_layers() const {
  return static_cast<int>(state_->layers.size());
}
double QuantizedReferenceExecutor::threshold(int layer, int neuron) const {
  return state_->layers[static_cast<std::size_t>(layer)]
      .params[static_cast<std::size_t>(neuron)]
      .vth;
}

Status QuantizedReferenceExecutor::Run(std::span<const std::uint8_t> input_spikes, int timesteps,
                                       QuantizedInference* out, bool record_voltages) {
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
  for (std::size_t i = 0; i < input_spikes.size(); ++i) {
    if (input_spikes[i] > 1) {
      return InvalidArgumentError("input spike at step " + std::to_string(i / s.num_inputs + 1) +
                                  ", input " + std::to_string(i % s.num_inputs) + " is " +
                                  std::to_string(input_spikes[i]) + ", expected 0 or 1");
    }
  }
  out->neuron_spike_counts.resize(s.layers.size());
  out->voltages.resize(record_voltages ? s.layers.size() : 0);
  for (std::size_t k = 0; k < s.layers.size(); ++k) {
    State::Layer& l = s.layers[k];
    std::fill(l.u.begin(), l.u.end(), 0);
    std::fill(l.v.begin(), l.v.end(), 0);
    std::fill(l.refractory.begin(), l.refractory.end(), 0);
    std::fill(l.exact_u.begin(), l.exact_u.end(), 0.0);
    std::fill(l.exact_v.begin(), l.exact_v.end(), 0.0);
    std::fill(l.history.begin(), l.history.end(), 0);
    out->neuron_spike_counts[k].assign(static_cast<std::size_t>(l.outputs), 0);
    if (record_voltages) {
      out->voltages[k].assign(static_cast<std::size_t>(timesteps) * l.outputs, 0.0);
    }
  }
  for (int t = 0; t < timesteps; ++t) {
    const std::uint8_t* previous = input_spikes.data() + static_cast<std::size_t>(t) * s.num_inputs;
    for (std::size_t k = 0; k < s.layers.size(); ++k) {
      State::Layer& l = s.layers[k];
      if (l.slots == 0) {
        std::copy(l.bias.begin(), l.bias.end(), l.q.begin());
        AddSpikingRows(l.weights, l.outputs, {previous, static_cast<std::size_t>(l.inputs)},
                       &l.spiking, &l.q);
      } else {
        // A synapse with delay d carries the input of step t - d (nothing
        // before step 1); a delayed bias starts at step 1 + d. Per delay
        // value, the rows of the sources that spiked d steps ago, each entry
        // added where its synapse has that delay (exact integer sums, so the
        // order is free).
        std::copy_n(previous, l.inputs,
                    l.history.begin() + static_cast<std::ptrdiff_t>(t % l.slots) * l.inputs);
        for (int n = 0; n < l.outputs; ++n) {
          l.q[n] = t >= l.bias_delays[static_cast<std::size_t>(n)] ? l.bias[n] : 0;
        }
        for (const int d : l.delay_values) {
          if (t < d) continue;
          const std::uint8_t* then =
              l.history.data() + static_cast<std::size_t>((t - d) % l.slots) * l.inputs;
          for (int i = 0; i < l.inputs; ++i) {
            if (then[i] == 0) continue;
            const std::size_t row = static_cast<std::size_t>(i) * l.outputs;
            const std::int32_t* w = l.weights.data() + row;
            const std::uint8_t* delay = l.delays.data() + row;
            std::int64_t* q_out = l.q.data();
            for (int n = 0; n < l.outputs; ++n) q_out[n] += delay[n] == d ? w[n] : 0;
          }
        }
      }
      // l.spikes still holds this layer's spikes of the previous step.
      if (!l.recurrent.empty()) AddSpikingRows(l.recurrent, l.outputs, l.spikes, &l.spiking, &l.q);
      std::vector<int>& counts = out->neuron_spike_counts[k];
      for (int n = 0; n < l.outputs; ++n) {
        const loihi::StepParams& p = l.params[n];
        double v_before_decision = 0;
        bool fire = false;
        if (s.decays == DecayArithmetic::kTruncating) {
          // v is 0 after a spike; the voltage the threshold saw is reported.
          const loihi::StepOutcome step =
              loihi::StepCompartmentWithVoltage(l.q[n], p, l.u[n], l.v[n], l.refractory[n]);
          fire = step.spiked;
          v_before_decision = static_cast<double>(step.v_decided);
        } else {
          double& u = l.exact_u[n];
          double& v = l.exact_v[n];
          u = u * p.u_retained / loihi::kDecayUnity + static_cast<double>(l.q[n]);
          // The float model's reset: a neuron that spiked restarts from u.
          v = (l.spikes[n] != 0 ? 0.0 : v * p.v_retained / loihi::kDecayUnity) + u + p.bias;
          v = std::clamp<double>(v, p.vmin, p.vmax);
          v_before_decision = v;
          fire = v > p.vth;
        }
        if (record_voltages) {
          out->voltages[k][static_cast<std::size_t>(t) * l.outputs + n] = v_before_decision;
        }
        l.spikes[n] = fire ? 1 : 0;
        counts[static_cast<std::size_t>(n)] += fire ? 1 : 0;
      }
      previous = l.spikes.data();
    }
  }
  // Leave no stale spikes for the next Run's exact-mode reset term.
  for (State::Layer& l : s.layers) std::fill(l.spikes.begin(), l.spikes.end(), 0);
  return OkStatus();
}

}  // namespace sddpg::fidelity
