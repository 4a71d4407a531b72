#include "sddpg/x86_host/encoder.h"

#include <cassert>
#include <cmath>

namespace sddpg::x86_host {
namespace {

constexpr std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

std::uint64_t SplitMix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace

void Xoshiro256::Seed(std::uint64_t seed) {
  for (std::uint64_t& word : s_) word = SplitMix64(seed);
}

std::uint64_t Xoshiro256::Next() {
  const std::uint64_t result = Rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = Rotl(s_[3], 45);
  return result;
}

double Xoshiro256::NextGaussian() {
  // 1 - U is in (0, 1], so the logarithm is finite.
  const double u1 = 1.0 - NextUniform();
  const double u2 = NextUniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

double PoissonEncoder::EffectiveRate(double p) const {
  if (quantization_ == RateQuantization::kFullPrecision) return p;
  return std::nearbyint(p * 100.0) / 100.0;
}

void PoissonEncoder::Encode(std::span<const float> probabilities, std::span<std::uint8_t> spikes) {
  assert(probabilities.size() == spikes.size());
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    // U in [0, 1) < rate: rate 0 never spikes, rate 1 always does.
    spikes[i] = rng_.NextUniform() < EffectiveRate(probabilities[i]) ? 1 : 0;
  }
}

void PoissonEncoder::EncodeWindow(std::span<const float> probabilities, int timesteps,
                                  std::span<std::uint8_t> spikes) {
  const std::size_t n = probabilities.size();
  assert(spikes.size() == n * static_cast<std::size_t>(timesteps));
  for (int t = 0; t < timesteps; ++t) {
    Encode(probabilities, spikes.subspan(static_cast<std::size_t>(t) * n, n));
  }
}

}  // namespace sddpg::x86_host
