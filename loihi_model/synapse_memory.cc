#include "sddpg/loihi_model/synapse_memory.h"

#include <cstdint>
#include <string>

#include "sddpg/loihi_model/arithmetic.h"

namespace sddpg::loihi {

StatusOr<int> IndexBits(int max_index) {
  if (max_index < 0) {
    return InvalidArgumentError("synapse index " + std::to_string(max_index) +
                                " is negative; indices are 0.." + std::to_string(kMaxSynapseIndex));
  }
  if (max_index > kMaxSynapseIndex) {
    return OutOfRangeError("synapse index " + std::to_string(max_index) + " needs more than " +
                           std::to_string(kIndexBitsMap.back()) + " index bits (max index " +
                           std::to_string(kMaxSynapseIndex) + "); split the target list");
  }
  return IndexBitsOf(max_index);
}

StatusOr<std::int64_t> SynapseListBits(std::int64_t num_synapses, int real_weight_bits,
                                       SynapseEncoding encoding, int max_index, int delay_bits,
                                       int tag_bits) {
  // Bounded so that n * entry_bits cannot overflow; far above any core's
  // 1024 * 4096 possible synapses.
  constexpr std::int64_t kMaxSynapses = std::int64_t{1} << 40;
  if (num_synapses < 0 || num_synapses > kMaxSynapses) {
    return InvalidArgumentError("synapse count " + std::to_string(num_synapses) +
                                " is outside [0, 2^40]");
  }
  if (!IsValidWeightBits(real_weight_bits)) {
    return InvalidArgumentError("weight bits " + std::to_string(real_weight_bits) +
                                " is not one of 0, 1, 2, 3, 4, 5, 6, 8");
  }
  if (delay_bits < 0 || delay_bits > 15 || tag_bits < 0 || tag_bits > 15) {
    return InvalidArgumentError("delay bits " + std::to_string(delay_bits) + " / tag bits " +
                                std::to_string(tag_bits) + " must each be in [0, 15]");
  }
  int entry_bits = real_weight_bits + delay_bits + tag_bits;
  switch (encoding) {
    case SynapseEncoding::kDense:
      break;
    case SynapseEncoding::kSparse: {
      ASSIGN_OR_RETURN(const int idx_bits, IndexBits(max_index));
      entry_bits += idx_bits;
      break;
    }
    default:
      return InvalidArgumentError("synapse encoding " + std::to_string(static_cast<int>(encoding)) +
                                  " is neither dense (0) nor sparse (1)");
  }
  return ListBitsOf(num_synapses, entry_bits);
}

StatusOr<EncodingChoice> ChooseSynapseEncoding(std::span<const std::int32_t> targets,
                                               int real_weight_bits) {
  EncodingChoice choice;
  if (targets.empty()) {
    // Validate the format anyway so that a bad bit count is never silently accepted.
    ASSIGN_OR_RETURN(choice.sparse_bits,
                     SynapseListBits(0, real_weight_bits, SynapseEncoding::kSparse, 0));
    choice.encoding = SynapseEncoding::kDense;
    choice.dense_bits = 0;
    return choice;
  }
  std::int32_t lo = targets[0];
  std::int32_t hi = targets[0];
  bool consecutive = true;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const std::int32_t t = targets[i];
    if (t < 0) {
      return InvalidArgumentError("target compartment " + std::to_string(t) + " at entry " +
                                  std::to_string(i) + " is negative");
    }
    lo = t < lo ? t : lo;
    hi = t > hi ? t : hi;
    if (static_cast<std::int64_t>(t) !=
        static_cast<std::int64_t>(targets[0]) + static_cast<std::int64_t>(i)) {
      consecutive = false;
    }
  }
  const std::int64_t n = static_cast<std::int64_t>(targets.size());
  choice.base = lo;
  const std::int64_t span = static_cast<std::int64_t>(hi) - lo;
  if (span > kMaxSynapseIndex) {
    return OutOfRangeError("target compartments " + std::to_string(lo) + ".." + std::to_string(hi) +
                           " span more than " + std::to_string(kMaxSynapseIndex + 1) + " indices");
  }
  ASSIGN_OR_RETURN(
      choice.sparse_bits,
      SynapseListBits(n, real_weight_bits, SynapseEncoding::kSparse, static_cast<int>(span)));
  choice.encoding = SynapseEncoding::kSparse;
  choice.bits = choice.sparse_bits;
  if (consecutive) {
    ASSIGN_OR_RETURN(const std::int64_t dense,
                     SynapseListBits(n, real_weight_bits, SynapseEncoding::kDense, 0));
    choice.dense_bits = dense;
    if (dense <= choice.sparse_bits) {
      choice.encoding = SynapseEncoding::kDense;
      choice.bits = dense;
    }
  }
  return choice;
}

StatusOr<std::int64_t> PopulationTableBits(std::span<const PopulationRowShape> rows,
                                           int real_weight_bits) {
  std::int64_t bits = 0;
  for (const PopulationRowShape& row : rows) {
    ASSIGN_OR_RETURN(
        const std::int64_t row_bits,
        SynapseListBits(row.entries, real_weight_bits, SynapseEncoding::kSparse, row.max_index));
    bits += row_bits;
  }
  return bits;
}

}  // namespace sddpg::loihi
