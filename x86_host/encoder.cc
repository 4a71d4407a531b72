#include "sddpg/x86_host/encoder.h"

#include <cassert>
#include <cmath>

namespace sddpg::x86_host {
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
