// Host <-> chip channel messages as the reference deployment sent them
// (SDDPG.md 6): the 24 input probabilities, quantized to 1/100, travel four
// to a 32-bit channel word, 7 bits each (bits 0-6, 7-13, 14-20, 21-27; the
// top 4 bits are zero). The chip sends back one int32 spike count per output.
#ifndef SDDPG_X86_HOST_CHANNEL_H_
#define SDDPG_X86_HOST_CHANNEL_H_

#include <cstdint>
#include <span>

#include "sddpg/base/status.h"

namespace sddpg::x86_host {

inline constexpr int kProbabilitiesPerWord = 4;
inline constexpr int kBitsPerProbability = 7;

constexpr int PackedWords(int num_inputs) {
  return (num_inputs + kProbabilitiesPerWord - 1) / kProbabilitiesPerWord;
}

// p in [0, 1] -> round(100 p) in 0..100, packed. `words` must hold
// PackedWords(probabilities.size()) entries.
void PackProbabilities(std::span<const float> probabilities, std::span<std::uint32_t> words);

// The inverse: probabilities[i] = field / 100. DataLoss when a field is above
// 100 or the unused top bits are set (a corrupt message).
Status UnpackProbabilities(std::span<const std::uint32_t> words, std::span<float> probabilities);

}  // namespace sddpg::x86_host

#endif  // SDDPG_X86_HOST_CHANNEL_H_
