// The quantization pass: float weights, biases and thresholds to the integer
// fields of Loihi synapses and compartment profiles (SDDPG.md section 6).
#include <algorithm>
#include <cmath>
#include <numeric>

#include "sddpg/compiler/compile.h"
#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/loihi_model/chip.h"

namespace sddpg::compiler {
namespace {

// The largest integer weight magnitude: 8-bit magnitudes with a separate
// sign group, or 8 signed bits in mixed mode, whose step of 2 tops out at 254.
int MaxWeightMagnitude(SignHandling sign) {
  return sign == SignHandling::kSplit ? loihi::kWeightMax
                                      : loihi::RepresentableWeights(8, loihi::SignMode::kMixed).max;
}

// Scaled value -> integer weight, and whether the rounded value was outside
// the representable range (split: an 8-bit magnitude on the axon of its sign).
class ValueQuantizer {
 public:
  explicit ValueQuantizer(const CompileOptions& options)
      : split_(options.sign_handling != SignHandling::kMixed),
        mixed_(8, loihi::SignMode::kMixed, options.weight_rounding),
        excitatory_(8, loihi::SignMode::kExcitatory, options.weight_rounding),
        inhibitory_(8, loihi::SignMode::kInhibitory, options.weight_rounding) {}

  loihi::QuantizedWeight operator()(double scaled) const {
    if (!split_) return mixed_(scaled);
    return scaled < 0 ? inhibitory_(scaled) : excitatory_(scaled);
  }

 private:
  bool split_;
  loihi::WeightQuantizer mixed_;
  loihi::WeightQuantizer excitatory_;
  loihi::WeightQuantizer inhibitory_;
};

// Sorts neurons by their own best scale and cuts them into `groups` runs of
// (nearly) equal size; each group takes its smallest member's scale so that
// no weight of the group clips.
std::vector<double> GroupScales(const std::vector<double>& own_scale, int groups) {
  const std::size_t n = own_scale.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return own_scale[a] < own_scale[b]; });
  std::vector<double> scale(n);
  const std::size_t g = std::min<std::size_t>(static_cast<std::size_t>(groups), n);
  for (std::size_t group = 0; group < g; ++group) {
    const std::size_t begin = group * n / g;
    const std::size_t end = (group + 1) * n / g;
    for (std::size_t i = begin; i < end; ++i) scale[order[i]] = own_scale[order[begin]];
  }
  return scale;
}

}  // namespace

std::string_view ScalingName(Scaling s) {
  return s == Scaling::kPerNeuron ? "per-neuron" : "per-layer";
}
std::string_view SignHandlingName(SignHandling s) {
  return s == SignHandling::kMixed ? "mixed" : "split";
}
std::string_view SynapseEncodingChoiceName(SynapseEncodingChoice e) {
  switch (e) {
    case SynapseEncodingChoice::kAuto:
      return "auto";
    case SynapseEncodingChoice::kSparse:
      return "sparse";
    case SynapseEncodingChoice::kDense:
      return "dense";
  }
  return "unknown";
}

std::string_view ConvLoweringName(ConvLowering c) {
  return c == ConvLowering::kShared ? "shared" : "dense";
}

std::string_view PlacementName(Placement p) {
  switch (p) {
    case Placement::kPack:
      return "pack";
    case Placement::kSpread:
      return "spread";
    case Placement::kReference:
      return "reference";
  }
  return "unknown";
}

StatusOr<std::vector<ir::QuantizedLayer>> Quantize(const ir::SanModel& model,
                                                   const CompileOptions& options) {
  RETURN_IF_ERROR(model.Validate());
  // A layer's groups share its cores' threshold registers (the partitioner
  // splits cores so that no core holds more than the chip's 8).
  if (options.threshold_profiles < 1 ||
      options.threshold_profiles > loihi::kCoreLimits.threshold_configs) {
    return InvalidArgumentError("threshold profiles " + std::to_string(options.threshold_profiles) +
                                " must be in 1.." +
                                std::to_string(loihi::kCoreLimits.threshold_configs) +
                                " (a core holds 8 threshold configurations)");
  }
  const double w_max = MaxWeightMagnitude(options.sign_handling);
  const ValueQuantizer quantize_value(options);
  std::vector<ir::QuantizedLayer> out;
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    const ir::SanLayer& layer = model.layers[k];
    const ir::DenseLayer& dense = layer.dense;
    ir::QuantizedLayer q;
    ir::LayerReport& r = q.report;
    r.name = dense.name.empty() ? "layer" + std::to_string(k) : dense.name;
    r.inputs = dense.inputs;
    r.outputs = dense.outputs;

    // Each neuron's own scale, then the scale it gets: the layer's single
    // scale, or its group's under per-neuron scaling.
    std::vector<double> own(dense.outputs);
    for (int n = 0; n < dense.outputs; ++n) {
      float m = std::fabs(dense.bias[n]);
      for (int i = 0; i < dense.inputs; ++i) m = std::max(m, std::fabs(dense.Weight(n, i)));
      // The scale must cover the recurrent weights too: they share the
      // neuron's integer units.
      if (layer.recurrent.has_value()) {
        for (int i = 0; i < dense.outputs; ++i) {
          m = std::max(m, std::fabs(layer.recurrent->Weight(n, i)));
        }
      }
      own[n] = m > 0 ? w_max / m : 0.0;
    }
    const float layer_max =
        std::max({dense.MaxAbsWeight(), dense.MaxAbsBias(),
                  layer.recurrent.has_value() ? layer.recurrent->MaxAbsWeight() : 0.0f});
    if (layer_max == 0) return InvalidArgumentError(r.name + ": every weight and bias is zero");
    const double layer_scale = w_max / layer_max;
    for (double& s : own) s = s > 0 ? s : layer_scale;  // an all-zero neuron keeps any scale
    if (options.scaling == Scaling::kPerNeuron) {
      q.neuron_scale = GroupScales(own, options.threshold_profiles);
    } else {
      q.neuron_scale.assign(dense.outputs, layer_scale);
    }

    q.weights.resize(dense.weights.size());
    q.bias.resize(dense.outputs);
    q.neuron_vth_mant.resize(dense.outputs);
    double error_sum = 0;
    std::int64_t worst_q = 0;
    for (int n = 0; n < dense.outputs; ++n) {
      const double s = q.neuron_scale[n];
      std::int64_t positive = 0, negative = 0;
      auto quantize = [&](float w) {
        const loihi::QuantizedWeight quantized = quantize_value(s * w);
        const std::int32_t wi = quantized.value;
        r.values_clipped += quantized.clipped ? 1 : 0;
        r.weights_rounded_to_zero += (w != 0 && wi == 0) ? 1 : 0;
        const double err = std::fabs(wi / s - w);
        r.max_abs_error = std::max(r.max_abs_error, err);
        error_sum += err;
        (wi > 0 ? positive : negative) += std::abs(wi);
        return wi;
      };
      for (int i = 0; i < dense.inputs; ++i) {
        q.weights[static_cast<std::size_t>(n) * dense.inputs + i] = quantize(dense.Weight(n, i));
      }
      q.bias[n] = quantize(dense.bias[n]);
      if (layer.recurrent.has_value()) {
        q.recurrent_weights.resize(static_cast<std::size_t>(dense.outputs) * dense.outputs);
        for (int i = 0; i < dense.outputs; ++i) {
          q.recurrent_weights[static_cast<std::size_t>(n) * dense.outputs + i] =
              quantize(layer.recurrent->Weight(n, i));
        }
      }
      worst_q = std::max(worst_q, std::max(positive, negative) << loihi::kWeightAlignShift);
      // Rounded like the weights: the reference code's int() truncated both.
      // A read-out's threshold is out of reach by construction instead.
      const std::int64_t vth =
          layer.neuron.readout
              ? loihi::kReadoutVthMant
              : loihi::QuantizeMantissa(s * layer.neuron.threshold, options.weight_rounding);
      if (vth < 0 || vth > loihi::kVthMantMax) {
        return InvalidArgumentError(r.name + ": neuron " + std::to_string(n) +
                                    " threshold mantissa " + std::to_string(vth) +
                                    " is outside 0.." + std::to_string(loihi::kVthMantMax));
      }
      q.neuron_vth_mant[n] = static_cast<std::int32_t>(vth);
    }
    r.mean_abs_error = error_sum / static_cast<double>(dense.weights.size() + dense.bias.size() +
                                                       q.recurrent_weights.size());
    r.worst_case_q = worst_q;
    const auto smallest = std::min_element(q.neuron_scale.begin(), q.neuron_scale.end());
    r.scale = *smallest;
    r.vth_mant = q.neuron_vth_mant[smallest - q.neuron_scale.begin()];
    std::vector<std::int32_t> thresholds = q.neuron_vth_mant;
    std::sort(thresholds.begin(), thresholds.end());
    r.distinct_thresholds =
        static_cast<int>(std::unique(thresholds.begin(), thresholds.end()) - thresholds.begin());

    if (options.reference_decays) {
      r.decay_u = 2048;
      r.decay_v = 1024;
    } else {
      auto du = loihi::DecayUFromFactor(layer.neuron.current_decay);
      if (!du.ok()) return du.status().WithContext(r.name);
      auto dv = loihi::DecayVFromFactor(layer.neuron.voltage_decay);
      if (!dv.ok()) return dv.status().WithContext(r.name);
      r.decay_u = *du;
      r.decay_v = *dv;
    }
    q.readout = layer.neuron.readout;
    if (dense.HasDelays()) {
      q.delays = dense.delays;
      q.bias_delays = dense.bias_delays;
      q.delay_bits = loihi::DelayBitsFor(dense.MaxDelay());
    }
    r.effective_current_decay = loihi::EffectiveCurrentDecay(r.decay_u);
    r.effective_voltage_decay = loihi::EffectiveVoltageDecay(r.decay_v);
    out.push_back(std::move(q));
  }
  return out;
}

}  // namespace sddpg::compiler
