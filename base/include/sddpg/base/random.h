// The project's one random generator: every stochastic part (Poisson
// encoding, lidar noise, action noise, training) draws from it, so a seed
// gives the same stream on every platform and in every stage.
#ifndef SDDPG_BASE_RANDOM_H_
#define SDDPG_BASE_RANDOM_H_

#include <cstdint>

namespace sddpg {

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

}  // namespace sddpg

#endif  // SDDPG_BASE_RANDOM_H_
