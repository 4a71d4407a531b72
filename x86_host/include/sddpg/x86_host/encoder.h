// What the embedded x86 (Lakemont) cores do each timestep before spikes are
// delivered: turn input probabilities into Poisson spikes (SDDPG.md 3 and 6).
#ifndef SDDPG_X86_HOST_ENCODER_H_
#define SDDPG_X86_HOST_ENCODER_H_

#include <cstdint>
#include <span>

#include "sddpg/base/random.h"

namespace sddpg::x86_host {

enum class RateQuantization {
  // The reference encoder: p quantized to 1/100 (round(100 p)), then a spike
  // when rand() < (RAND_MAX / 100) * p100, i.e. with probability p100 / 100.
  kHundredths,
  // p as given (the float model's Poisson input).
  kFullPrecision,
};

class PoissonEncoder {
 public:
  PoissonEncoder(std::uint64_t seed, RateQuantization quantization = RateQuantization::kHundredths)
      : rng_(seed), quantization_(quantization) {}

  // The probability the encoder really uses for p (p must be in [0, 1]).
  double EffectiveRate(double p) const;
  // One timestep: spikes[i] = 1 with probability EffectiveRate(p[i]), else 0.
  void Encode(std::span<const float> probabilities, std::span<std::uint8_t> spikes);
  // One inference window: `spikes` holds timesteps x probabilities.size()
  // values, row t-1 for step t, drawn step after step (the same stream as
  // `timesteps` Encode calls).
  void EncodeWindow(std::span<const float> probabilities, int timesteps,
                    std::span<std::uint8_t> spikes);
  void Reseed(std::uint64_t seed) { rng_.Seed(seed); }

 private:
  Xoshiro256 rng_;
  RateQuantization quantization_;
};

}  // namespace sddpg::x86_host

#endif  // SDDPG_X86_HOST_ENCODER_H_
