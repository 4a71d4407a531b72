#include "sddpg/x86_host/channel.h"

#include <cassert>
#include <cmath>
#include <string>

namespace sddpg::x86_host {

void PackProbabilities(std::span<const float> probabilities, std::span<std::uint32_t> words) {
  assert(words.size() >=
         static_cast<std::size_t>(PackedWords(static_cast<int>(probabilities.size()))));
  for (std::uint32_t& w : words) w = 0;
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    const auto p100 = static_cast<std::uint32_t>(std::nearbyint(probabilities[i] * 100.0f));
    words[i / kProbabilitiesPerWord] |= p100 << (kBitsPerProbability * (i % kProbabilitiesPerWord));
  }
}

Status UnpackProbabilities(std::span<const std::uint32_t> words, std::span<float> probabilities) {
  constexpr std::uint32_t kMask = (1u << kBitsPerProbability) - 1;
  constexpr int kUsedBits = kBitsPerProbability * kProbabilitiesPerWord;
  for (std::size_t w = 0; w < words.size(); ++w) {
    if (words[w] >> kUsedBits != 0) {
      return DataLossError("channel word " + std::to_string(w) + " has bits above bit " +
                           std::to_string(kUsedBits - 1) + " set");
    }
  }
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    const std::size_t w = i / kProbabilitiesPerWord;
    if (w >= words.size()) return OutOfRangeError("channel message too short for the inputs");
    const std::uint32_t field =
        (words[w] >> (kBitsPerProbability * (i % kProbabilitiesPerWord))) & kMask;
    if (field > 100) {
      return DataLossError("channel input " + std::to_string(i) + " holds " +
                           std::to_string(field) + ", expected 0..100 hundredths");
    }
    probabilities[i] = static_cast<float>(field) / 100.0f;
  }
  return OkStatus();
}

}  // namespace sddpg::x86_host
