// Synapse-memory cost of an input axon's synapse list, as nengo-loihi counts
// it against a core's 1 048 576 bits (spec/LOIHI.md "Per-core limits").
//
// Source: nengo-loihi `nengo_loihi/block.py`:
//  - SynapseConfig.bits_per_axon(n_weights): per-entry bits are
//    realWgtBits + delayBits + tagBits, plus realIdxBits when compression is 0
//    (sparse; compression 3, dense, adds none). The list is cut into chunks of
//    numSynapses + 1 entries (Synapse._set_weights_indices sets numSynapses =
//    63, so 64 entries); each chunk adds a 4-bit synapse-index field and a
//    6-bit entry-count field (synapse_idx_bits, n_synapses_bits) and is rounded
//    up to a whole 64-bit word.
//  - Synapse.idx_bits(): b = ceil(log2(max_ind + 1)) where max_ind is the
//    largest target index stored in the list (relative to the axon's
//    compartment base), then the smallest entry of INDEX_BITS_MAP
//    {0, 6, 7, 8, 9, 10, 11, 12} that is >= b. So max index 0 costs 0 bits,
//    1..63 cost 6, 64..127 cost 7, ..., 2048..4095 cost 12; 4096 and above
//    cannot be encoded.
//  - SynapseConfig defaults: delay_bits = 0, tag_bits = 0 (no learning tags;
//    the SAN uses no synaptic delays), weight_bits code 7 = 8 bits.
// Worked example: 256 dense 8-bit synapses are 4 chunks of 64; each chunk is
// 64 * 8 + 4 + 6 = 522 bits -> 576 (9 words); total 2304 bits.
#ifndef SDDPG_LOIHI_MODEL_SYNAPSE_MEMORY_H_
#define SDDPG_LOIHI_MODEL_SYNAPSE_MEMORY_H_

#include <array>
#include <bit>
#include <cstdint>
#include <optional>
#include <span>

#include "sddpg/base/status.h"

namespace sddpg::loihi {

// Same numbering as lnet.fbs SynapseEncoding (nengo-loihi's compression codes
// are 3 for dense and 0 for sparse).
enum class SynapseEncoding : std::uint8_t {
  kDense = 0,   // one entry per target, consecutive ascending compartments, no index
  kSparse = 1,  // each entry stores its target index (pays idxBits)
};

inline constexpr int kSynapsesPerChunk = 64;    // numSynapses (6-bit field, 63) + 1
inline constexpr int kChunkSynapseIdxBits = 4;  // nengo-loihi synapse_idx_bits
inline constexpr int kChunkCountBits = 6;       // nengo-loihi n_synapses_bits
inline constexpr int kChunkHeaderBits = kChunkSynapseIdxBits + kChunkCountBits;  // 10
inline constexpr int kSynapseWordBits = 64;
inline constexpr int kDefaultDelayBits = 0;
inline constexpr int kDefaultTagBits = 0;
// idxBits register code 0..7 -> stored index bits (SynapseConfig.INDEX_BITS_MAP).
inline constexpr std::array<int, 8> kIndexBitsMap = {0, 6, 7, 8, 9, 10, 11, 12};
inline constexpr int kMaxSynapseIndex = (1 << 12) - 1;  // 4095

// Stored index bits for a list whose largest relative target index is
// max_index (0..4095); OutOfRange beyond, InvalidArgument below 0.
StatusOr<int> IndexBits(int max_index);

// Bits of one chunk of n entries of entry_bits each, rounded up to 64.
constexpr std::int64_t ChunkBits(std::int64_t n, int entry_bits) {
  const std::int64_t raw = n * entry_bits + kChunkHeaderBits;
  return (raw + kSynapseWordBits - 1) / kSynapseWordBits * kSynapseWordBits;
}

// IndexBits without the range check, for callers that bound max_index to
// 0..kMaxSynapseIndex themselves (the compiler's per-weight cost updates):
// ceil(log2(max_index + 1)) bits, rounded up to the map's smallest entry
// above it, 6.
constexpr int IndexBitsOf(int max_index) {
  const int needed = std::bit_width(static_cast<unsigned>(max_index));
  return needed == 0 ? 0 : (needed < kIndexBitsMap[1] ? kIndexBitsMap[1] : needed);
}

// SynapseListBits without the argument checks, from the per-entry bits
// (weight + delay + tag, + index bits when sparse): full 64-entry chunks plus
// one partial chunk.
constexpr std::int64_t ListBitsOf(std::int64_t num_synapses, int entry_bits) {
  const std::int64_t rest = num_synapses % kSynapsesPerChunk;
  return num_synapses / kSynapsesPerChunk * ChunkBits(kSynapsesPerChunk, entry_bits) +
         (rest > 0 ? ChunkBits(rest, entry_bits) : 0);
}

// Total bits of one input axon's list of num_synapses entries: full 64-entry
// chunks plus one partial chunk. 0 synapses cost 0 bits. real_weight_bits
// must be one of {0,1,2,3,4,5,6,8}; max_index matters only in sparse mode
// (the largest target index stored, relative to the axon's base).
// delay_bits and tag_bits are accepted in 0..15 each (a loose bound that keeps
// the arithmetic safe; the SAN uses 0 for both, as nengo-loihi does).
StatusOr<std::int64_t> SynapseListBits(std::int64_t num_synapses, int real_weight_bits,
                                       SynapseEncoding encoding, int max_index,
                                       int delay_bits = kDefaultDelayBits,
                                       int tag_bits = kDefaultTagBits);

struct EncodingChoice {
  SynapseEncoding encoding = SynapseEncoding::kSparse;
  std::int64_t bits = 0;                   // cost of the chosen encoding
  std::int64_t sparse_bits = 0;            // what sparse would cost
  std::optional<std::int64_t> dense_bits;  // set only when dense is possible
  int base = 0;                            // the compartment index that entry 0 / index 0 refers to
};

// The cheaper encoding for one axon's target list (compartment ids on the
// target core, in list order). Dense is possible only when the targets are
// consecutive ascending (t[i] = t[0] + i) and, paying no index bits, is then
// never dearer than sparse. Sparse indices are taken relative to the smallest
// target, which the format's cIdxOffset / the axon's cxBase absorbs (LOIHI.md:
// compartment = idx * (cIdxMult + 1) + cIdxOffset + cxBase). An empty list costs
// 0 bits (dense). InvalidArgument for negative ids, OutOfRange when the index
// span exceeds 4095.
StatusOr<EncodingChoice> ChooseSynapseEncoding(std::span<const std::int32_t> targets,
                                               int real_weight_bits);

// One row (atom) of a population axon's shared table: its entries and the
// largest index stored, relative to the axon's compartment base.
struct PopulationRowShape {
  std::int64_t entries = 0;
  int max_index = 0;
};

// Bits of one shared table of population axons (nengo-loihi
// Synapse.axon_to_weight_map: every axon naming the table reads the same
// weights, so a core stores it once however many axons use it). Each row is
// costed as its own sparse list (SynapseListBits): a spike's atom selects
// one row, whose chunks carry their own headers. This is one list per atom,
// where nengo-loihi's Synapse.bits() costs a (atoms x targets) table as one
// list of atoms * targets entries; ours never costs less. Empty rows cost 0.
StatusOr<std::int64_t> PopulationTableBits(std::span<const PopulationRowShape> rows,
                                           int real_weight_bits);

}  // namespace sddpg::loihi

#endif  // SDDPG_LOIHI_MODEL_SYNAPSE_MEMORY_H_
