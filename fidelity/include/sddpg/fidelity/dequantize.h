// The yardsticks of the emulator's fidelity (issue 4, docs/FIDELITY.md):
//
//  - DequantizeModel: a float SanModel made from the compiled integers, i.e.
//    the quantized weights, biases and thresholds divided back by their
//    scale, with the decay factors the hardware really applies. Run by the
//    FloatReferenceExecutor it isolates what the chip's integer arithmetic
//    adds on top of quantization.
//  - QuantizedReferenceExecutor: the same integer layers run directly, layer
//    after layer in one timestep (no pipeline, no routing, no host schedule),
//    either with the chip's truncating decays (loihi_model/arithmetic.h) or
//    with exact rational decays in the same integer units. The first must
//    match the engine on every inference; the second must match the
//    dequantized float model; where the two differ a neuron's voltage lies
//    within a truncation error of its threshold.
//
// One threshold per layer. SanModel holds one V_th per layer, but per-neuron
// scaling gives each neuron n its own scale s_n and mantissa vth_n. The LIF
// update is linear and homogeneous in (weight row, bias, threshold) of a
// neuron: multiplying all three by a positive factor a multiplies c(t) and
// v(t) by a for every t, so `v > V_th` becomes `a v > a V_th` and no spike
// decision changes. Neuron n's dequantized row w_int / s_n, bias b_int / s_n
// and threshold vth_n / s_n are therefore multiplied by
// a_n = theta * s_n / vth_n, which gives every neuron the layer threshold
// theta and leaves the row as w_int * theta / vth_n. This needs vth_n > 0.
#ifndef SDDPG_FIDELITY_DEQUANTIZE_H_
#define SDDPG_FIDELITY_DEQUANTIZE_H_

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/loihi_model/arithmetic.h"

namespace sddpg::fidelity {

// Which positive per-layer factor the dequantized layer is expressed in.
// Both give the same spike decisions in exact arithmetic (see above); they
// differ only in float32 rounding.
enum class DequantizeUnits : std::uint8_t {
  // Float units. A layer whose neurons share one scale and one mantissa (per-
  // layer scaling) becomes w_int / s, b_int / s, threshold vth / s. Otherwise
  // every neuron is rescaled to the source threshold theta = V_th.
  kFloat = 0,
  // Binary units: w_int * 2^-k, b_int * 2^-k, threshold vth * 2^-k, with 2^k
  // the power of two nearest to the layer's scale. For a layer with one
  // mantissa every value and every partial sum of the float reference is
  // then exact in float32 (the d_c = 1/2, d_v = 3/4 products need only a few
  // more mantissa bits over T = 5 steps), so an integer tie v == vth stays a
  // tie instead of being broken by rounding. Layers with several mantissas
  // fall back to kFloat's rescaling, whose factors theta / vth_n are not
  // binary.
  kBinary = 1,
};

// `source` supplies the shape, names, T, decoding and V_th; `layers` is
// compiler::Quantize(source, options) (the same integers Compile lowers).
// Recurrent weights (QuantizedLayer::recurrent_weights) are dequantized with
// their neuron's factor, like its weight row, and the integer reference adds
// them from the layer's spikes of the previous step.
// Decays are the effective hardware factors of each layer's report:
// (4095 - dU) / 4096 and (4096 - dV) / 4096, so a --reference-decays program
// (dU = 2048) dequantizes with d_c = 2047/4096. InvalidArgument when the
// layer count or a layer's shape disagrees with `source`, or when a layer
// with several thresholds has a neuron whose mantissa is 0 (it cannot share
// a positive threshold).
StatusOr<ir::SanModel> DequantizeModel(const ir::SanModel& source,
                                       std::span<const ir::QuantizedLayer> layers,
                                       DequantizeUnits units = DequantizeUnits::kFloat);

// How the integer reference decays u and v.
enum class DecayArithmetic : std::uint8_t {
  // loihi::DecayCurrent / DecayVoltage: magnitude times retained numerator,
  // shifted right by 12 (truncation toward zero), as the chip does.
  kTruncating = 0,
  // The same factors in double precision without truncation: the chip's
  // integers with the float model's arithmetic.
  kExact = 1,
};

struct QuantizedInference {
  // Spike counts over the T steps: per layer, per neuron.
  std::vector<std::vector<int>> neuron_spike_counts;
  // With record_voltages: per layer, T x outputs (row t-1 for step t) of v
  // in q units (integer weight units times 2^6) before the spike decision,
  // i.e. the value compared with vth_n * 2^6.
  std::vector<std::vector<double>> voltages;
  std::span<const int> output_counts() const { return neuron_spike_counts.back(); }
};

class QuantizedReferenceExecutor {
 public:
  // `layers` as for DequantizeModel; the executor keeps its own copy. The
  // compartments use the compiler's profile (refractory delay 1, the widest
  // voltage limits), so kTruncating is the chip's arithmetic bit for bit.
  // InvalidArgument as DequantizeModel, or when a decay or threshold field is
  // out of range (loihi::MakeStepParams's message).
  static StatusOr<QuantizedReferenceExecutor> Create(
      const ir::SanModel& source, std::span<const ir::QuantizedLayer> layers,
      DecayArithmetic decays = DecayArithmetic::kTruncating);

  QuantizedReferenceExecutor(QuantizedReferenceExecutor&&) noexcept;
  QuantizedReferenceExecutor& operator=(QuantizedReferenceExecutor&&) noexcept;
  ~QuantizedReferenceExecutor();

  int num_inputs() const;
  int num_layers() const;
  // The threshold neuron n of `layer` compares v with, in q units.
  double threshold(int layer, int neuron) const;

  // `input_spikes` is T x num_inputs, values 0 or 1 (InvalidArgument
  // otherwise, naming the step and input). Every state starts at zero.
  Status Run(std::span<const std::uint8_t> input_spikes, int timesteps, QuantizedInference* out,
             bool record_voltages = false);

 private:
  struct State;
  explicit QuantizedReferenceExecutor(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_DEQUANTIZE_H_
