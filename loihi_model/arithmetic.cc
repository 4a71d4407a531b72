// Design-time helpers of arithmetic.h: range checks with messages, and the
// double -> register conversions the compiler needs. Nothing here is on the
// emulator's per-timestep path.
#include "sddpg/loihi_model/arithmetic.h"

#include <cmath>
#include <cstdint>
#include <string>

namespace sddpg::loihi {
namespace {

Status CheckRange(const char* field, std::int64_t value, std::int64_t lo, std::int64_t hi) {
  if (value >= lo && value <= hi) return OkStatus();
  return InvalidArgumentError("compartment profile field " + std::string(field) + " = " +
                              std::to_string(value) + " is outside [" + std::to_string(lo) + ", " +
                              std::to_string(hi) + "]");
}

Status CheckFactor(const char* what, double factor) {
  // Written so that NaN fails too.
  if (factor >= 0.0 && factor <= 1.0) return OkStatus();
  return InvalidArgumentError(std::string(what) + " decay factor " + std::to_string(factor) +
                              " is outside [0, 1] (the fraction of the state kept per step)");
}

// Nearest integer numerator n / 4096 to factor, clamped to [lo, hi]; ties go
// up (std::lround rounds half away from zero and factor >= 0).
int NearestNumerator(double factor, int lo, int hi) {
  const long n = std::lround(factor * kDecayUnity);
  return static_cast<int>(n < lo ? lo : (n > hi ? hi : n));
}

}  // namespace

StatusOr<int> DecayUFromFactor(double retained_factor) {
  RETURN_IF_ERROR(CheckFactor("current", retained_factor));
  // Retained numerator 4095 - dU spans 0..4095.
  return (kDecayUnity - 1) - NearestNumerator(retained_factor, 0, kDecayUnity - 1);
}

StatusOr<int> DecayVFromFactor(double retained_factor) {
  RETURN_IF_ERROR(CheckFactor("voltage", retained_factor));
  // Retained numerator 4096 - dV spans 1..4096.
  return kDecayUnity - NearestNumerator(retained_factor, 1, kDecayUnity);
}

StatusOr<BiasMantExp> BiasToMantExp(std::int64_t bias) {
  const std::int64_t mag = bias < 0 ? -bias : bias;
  for (int exp = 0; exp <= kBiasExpMax; ++exp) {
    if (mag > static_cast<std::int64_t>(kBiasMantMax) << exp) continue;
    const std::int64_t divisor = std::int64_t{1} << exp;
    // Exact integer round-half-even of bias / 2^exp.
    std::int64_t q = mag / divisor;
    const std::int64_t r = mag % divisor;
    if (2 * r > divisor || (2 * r == divisor && (q & 1) != 0)) ++q;
    const int mant = static_cast<int>(bias < 0 ? -q : q);
    return BiasMantExp{mant, exp};
  }
  return OutOfRangeError(
      "bias " + std::to_string(bias) + " exceeds the largest |bias_mant * 2^" +
      "bias_exp| = " + std::to_string(std::int64_t{kBiasMantMax} << kBiasExpMax) +
      " (mantissa +-4095, exponent 0..7)");
}

const char* WeightRoundingName(WeightRounding rounding) {
  switch (rounding) {
    case WeightRounding::kNearestEven:
      return "round";
    case WeightRounding::kTowardZero:
      return "truncate";
    case WeightRounding::kFloor:
      return "floor";
  }
  return "unknown";
}

QuantizedWeight QuantizeWeight(double w, int real_bits, SignMode mode, WeightRounding rounding) {
  assert(IsValidWeightBits(real_bits));
  return WeightQuantizer(real_bits, mode, rounding)(w);
}

std::int64_t QuantizeMantissa(double x, WeightRounding rounding) {
  // Bound first so every conversion below is defined; any value this large
  // fails the caller's register range check anyway. NaN maps to 0.
  constexpr double kBound = 4611686018427387904.0;  // 2^62
  if (std::isnan(x)) return 0;
  x = x < -kBound ? -kBound : (x > kBound ? kBound : x);
  switch (rounding) {
    case WeightRounding::kNearestEven:
      return std::llround(x);
    case WeightRounding::kTowardZero:
      return static_cast<std::int64_t>(std::trunc(x));
    case WeightRounding::kFloor:
      return static_cast<std::int64_t>(std::floor(x));
  }
  return 0;
}

std::int32_t LavaQuantizeWeight(double w, int num_weight_bits, SignMode mode) {
  assert(num_weight_bits >= 1 && num_weight_bits <= 8);
  if (std::isnan(w)) return 0;
  // The int32 store truncates toward zero; clipping to +-512 first keeps the
  // cast defined and changes nothing after the 8-bit clip below.
  const double bounded = w < -512.0 ? -512.0 : (w > 512.0 ? 512.0 : w);
  const std::int32_t whole = static_cast<std::int32_t>(std::trunc(bounded));
  const bool mixed = mode == SignMode::kMixed;
  const int shift = 8 - num_weight_bits + (mixed ? 1 : 0);
  // Inhibitory weights are clipped and truncated as magnitudes.
  std::int32_t m = mode == SignMode::kInhibitory ? -whole : whole;
  const std::int32_t m_lo = mixed ? kWeightMin : 0;
  m = m < m_lo ? m_lo : (m > kWeightMax ? kWeightMax : m);
  m = (m >> shift) * (std::int32_t{1} << shift);  // arithmetic shift: floor
  return mode == SignMode::kInhibitory ? -m : m;
}

std::int32_t RoundWeightForExponent(std::int32_t w, int real_bits, SignMode mode, int weight_exp) {
  assert(IsValidWeightBits(real_bits));
  const int shift = WeightShiftBits(real_bits, mode);
  const int s2 = shift + weight_exp;
  if (s2 >= 0) return w;
  const std::int64_t max_mant = shift >= 8 ? 0 : (std::int64_t{1} << (8 - shift)) - 1;
  const std::int64_t mant = w / (std::int64_t{1} << shift);  // exact for a value of the format
  const std::int64_t unit = std::int64_t{1} << -s2;
  // Round half-even of mant / unit, exactly, then back to a multiple of unit.
  const std::int64_t mag = mant < 0 ? -mant : mant;
  std::int64_t k = mag / unit;
  const std::int64_t r = mag % unit;
  if (2 * r > unit || (2 * r == unit && (k & 1) != 0)) ++k;
  std::int64_t rounded = (mant < 0 ? -k : k) * unit;
  rounded = rounded < -max_mant ? -max_mant : (rounded > max_mant ? max_mant : rounded);
  // The chip then shifts by s2 (floor); nengo-loihi writes that result back
  // in stored-weight units, q / 2^(6 + e).
  const std::int64_t shifted = rounded >> -s2;  // arithmetic shift: floor
  return static_cast<std::int32_t>(shifted * (std::int64_t{1} << -weight_exp));
}

StatusOr<StepParams> MakeStepParams(const CompartmentProfile& p, ArithmeticMode mode) {
  RETURN_IF_ERROR(CheckRange("decay_u", p.decay_u, 0, kDecayMax));
  RETURN_IF_ERROR(CheckRange("decay_v", p.decay_v, 0, kDecayMax));
  RETURN_IF_ERROR(CheckRange("vth_mant", p.vth_mant, 0, kVthMantMax));
  RETURN_IF_ERROR(CheckRange("bias_mant", p.bias_mant, kBiasMantMin, kBiasMantMax));
  RETURN_IF_ERROR(CheckRange("bias_exp", p.bias_exp, 0, kBiasExpMax));
  RETURN_IF_ERROR(CheckRange("refract_delay", p.refract_delay, kRefractDelayMin, kRefractDelayMax));
  RETURN_IF_ERROR(CheckRange("neg_vm_limit", p.neg_vm_limit, 0, kNegVmLimitMax));
  RETURN_IF_ERROR(CheckRange("pos_vm_limit", p.pos_vm_limit, 0, kPosVmLimitMax));
  if (mode == ArithmeticMode::kLava && p.refract_delay != 1) {
    return InvalidArgumentError(
        "compartment profile field refract_delay = " + std::to_string(p.refract_delay) +
        " needs a refractory period, which Lava's bit-accurate LIF "
        "(ArithmeticMode::kLava) does not have; use 1 or kNengoLoihi");
  }
  const VoltageLimits lim = ComputeVoltageLimits(p.neg_vm_limit, p.pos_vm_limit, mode);
  StepParams s;
  s.u_retained = CurrentRetained(p.decay_u);
  s.v_retained = VoltageRetained(p.decay_v);
  s.vth = VthFromMant(p.vth_mant);
  s.bias = BiasFromMantExp(p.bias_mant, p.bias_exp);
  s.vmin = lim.vmin;
  s.vmax = lim.vmax;
  s.refract_hold = static_cast<std::uint8_t>(p.refract_delay - 1);
  s.mode = mode;
  return s;
}

}  // namespace sddpg::loihi
