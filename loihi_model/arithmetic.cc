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

// Rounds to the nearest integer with ties to even, independent of the
// floating-point environment. |x| must be well inside the int64 range.
double RoundHalfEven(double x) {
  const double f = std::floor(x);
  const double diff = x - f;
  if (diff > 0.5) return f + 1.0;
  if (diff < 0.5) return f;
  return std::fmod(f, 2.0) == 0.0 ? f : f + 1.0;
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

std::int32_t QuantizeWeight(double w, int real_bits, SignMode mode, WeightRounding rounding) {
  assert(IsValidWeightBits(real_bits));
  if (std::isnan(w)) return 0;
  const std::int32_t step = WeightQuantStep(real_bits, mode);
  const WeightRange range = RepresentableWeights(real_bits, mode);
  // Clip first so the conversion to an integer below is always in range.
  const double lo = static_cast<double>(range.min) - step;
  const double hi = static_cast<double>(range.max) + step;
  const double x = (w < lo ? lo : (w > hi ? hi : w)) / step;
  double k = 0.0;
  switch (rounding) {
    case WeightRounding::kNearestEven:
      k = RoundHalfEven(x);
      break;
    case WeightRounding::kTowardZero:
      k = std::trunc(x);
      break;
    case WeightRounding::kFloor:
      k = std::floor(x);
      break;
  }
  const std::int32_t q = static_cast<std::int32_t>(k) * step;
  return q < range.min ? range.min : (q > range.max ? range.max : q);
}

StatusOr<StepParams> MakeStepParams(const CompartmentProfile& p, VoltageLimitMode mode) {
  RETURN_IF_ERROR(CheckRange("decay_u", p.decay_u, 0, kDecayMax));
  RETURN_IF_ERROR(CheckRange("decay_v", p.decay_v, 0, kDecayMax));
  RETURN_IF_ERROR(CheckRange("vth_mant", p.vth_mant, 0, kVthMantMax));
  RETURN_IF_ERROR(CheckRange("bias_mant", p.bias_mant, kBiasMantMin, kBiasMantMax));
  RETURN_IF_ERROR(CheckRange("bias_exp", p.bias_exp, 0, kBiasExpMax));
  RETURN_IF_ERROR(CheckRange("refract_delay", p.refract_delay, kRefractDelayMin, kRefractDelayMax));
  RETURN_IF_ERROR(CheckRange("neg_vm_limit", p.neg_vm_limit, 0, kNegVmLimitMax));
  RETURN_IF_ERROR(CheckRange("pos_vm_limit", p.pos_vm_limit, 0, kPosVmLimitMax));
  const VoltageLimits lim = ComputeVoltageLimits(p.neg_vm_limit, p.pos_vm_limit, mode);
  StepParams s;
  s.u_retained = CurrentRetained(p.decay_u);
  s.v_retained = VoltageRetained(p.decay_v);
  s.vth = VthFromMant(p.vth_mant);
  s.bias = BiasFromMantExp(p.bias_mant, p.bias_exp);
  s.vmin = lim.vmin;
  s.vmax = lim.vmax;
  s.refract_hold = static_cast<std::uint8_t>(p.refract_delay - 1);
  return s;
}

}  // namespace sddpg::loihi
