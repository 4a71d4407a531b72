// What the embedded x86 (Lakemont) cores do each timestep before spikes are
// delivered: turn input probabilities into Poisson spikes (SDDPG.md 3 and 6).
#ifndef SDDPG_X86_HOST_ENCODER_H_
#define SDDPG_X86_HOST_ENCODER_H_

#include <cstdint>
#include <span>

namespace sddpg::x86_host {

// xoshiro256** 1.0 (Blackman and Vigna, 2018, public domain algorithm):
// 256 bits of state, period 2^256 - 1, passes BigCrush; seeded through
// SplitMix64 so that any 64-bit seed gives a well-mixed state. Chosen for
// speed (a few cycles per draw) and because the same seed always gives the
// same stream on every platform, unlike std::rand.
class Xoshiro256 {
 public:
  explicit Xoshiro256(std::uint64_t seed) { Seed(seed); }
  void Seed(std::uint64_t seed);
  std::uint64_t Next();
  // Uniform in [0, 1) with 53 random bits.
  double NextUniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Standard normal (Box-Muller, one value per call; the pair's second half
  // is discarded so that the stream position does not depend on history).
  double NextGaussian();

 private:
  std::uint64_t s_[4];
};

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
