#include "sddpg/runtime/partition.h"

#include <algorithm>
#include <cassert>

namespace sddpg::runtime {
namespace {

// Splits units [0, n) with costs unit_cost into `parts` contiguous ranges;
// boundary i is the unit where the running cost is nearest to i/parts of
// the total. Returns parts + 1 boundaries.
std::vector<std::uint32_t> SplitEvenly(std::span<const std::uint64_t> unit_cost, int parts) {
  const std::size_t n = unit_cost.size();
  std::vector<std::uint64_t> prefix(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + unit_cost[i];
  std::vector<std::uint32_t> bounds(static_cast<std::size_t>(parts) + 1, 0);
  bounds.back() = static_cast<std::uint32_t>(n);
  std::size_t at = 0;
  for (int p = 1; p < parts; ++p) {
    // total * p / parts in integers, without overflow.
    const std::uint64_t total = prefix[n];
    const auto P = static_cast<std::uint64_t>(parts);
    const auto pp = static_cast<std::uint64_t>(p);
    const std::uint64_t target = total / P * pp + total % P * pp / P;
    while (at < n && prefix[at + 1] <= target) ++at;
    std::size_t cut = at;
    // The next unit's end may be nearer the target than its start.
    if (at < n && prefix[at + 1] - target < target - prefix[at]) cut = at + 1;
    cut = std::max<std::size_t>(cut, bounds[static_cast<std::size_t>(p) - 1]);
    bounds[static_cast<std::size_t>(p)] = static_cast<std::uint32_t>(cut);
  }
  return bounds;
}

}  // namespace

std::uint32_t CorePartition::ShareOf(std::uint32_t k) const {
  const auto it = std::upper_bound(core_begin.begin(), core_begin.end(), k);
  return static_cast<std::uint32_t>(it - core_begin.begin()) - 1;
}

CorePartition PartitionCores(std::span<const std::uint64_t> cost, std::span<const int> chip,
                             int ranks, int threads) {
  assert(cost.size() == chip.size() && ranks >= 1 && threads >= 1);
  CorePartition part;
  part.ranks = ranks;
  part.threads = threads;
  const std::size_t n = cost.size();

  // Rank boundaries, in cores: by whole chips when possible.
  std::vector<std::uint32_t> rank_begin;
  std::vector<std::uint32_t> chip_first;  // first core of each run of one chip
  bool sorted = true;
  for (std::size_t k = 0; k < n; ++k) {
    if (k == 0 || chip[k] != chip[k - 1]) {
      if (k > 0 && chip[k] < chip[k - 1]) sorted = false;
      chip_first.push_back(static_cast<std::uint32_t>(k));
    }
  }
  if (ranks > 1 && sorted && chip_first.size() >= static_cast<std::size_t>(ranks)) {
    std::vector<std::uint64_t> chip_cost(chip_first.size(), 0);
    for (std::size_t c = 0; c < chip_first.size(); ++c) {
      const std::size_t end = c + 1 < chip_first.size() ? chip_first[c + 1] : n;
      for (std::size_t k = chip_first[c]; k < end; ++k) chip_cost[c] += cost[k];
    }
    const std::vector<std::uint32_t> chip_bounds = SplitEvenly(chip_cost, ranks);
    for (int r = 0; r <= ranks; ++r) {
      const std::uint32_t c = chip_bounds[static_cast<std::size_t>(r)];
      rank_begin.push_back(c < chip_first.size() ? chip_first[c] : static_cast<std::uint32_t>(n));
    }
    part.whole_chips = true;
  } else {
    rank_begin = SplitEvenly(cost, ranks);
  }

  // Thread boundaries within each rank.
  part.core_begin.reserve(static_cast<std::size_t>(ranks) * threads + 1);
  for (int r = 0; r < ranks; ++r) {
    const std::uint32_t b = rank_begin[static_cast<std::size_t>(r)];
    const std::uint32_t e = rank_begin[static_cast<std::size_t>(r) + 1];
    const std::vector<std::uint32_t> t_bounds = SplitEvenly(cost.subspan(b, e - b), threads);
    for (int t = 0; t < threads; ++t)
      part.core_begin.push_back(b + t_bounds[static_cast<std::size_t>(t)]);
  }
  part.core_begin.push_back(static_cast<std::uint32_t>(n));
  return part;
}

}  // namespace sddpg::runtime
