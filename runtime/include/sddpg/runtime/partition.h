// How a program's cores are shared out: over ranks (processes, e.g. MPI),
// then over the threads of each rank. Every share is a contiguous range of
// cores in Program order, so the spikes of the shares concatenated in share
// order are the ascending spike list of the whole program (engine.h), and
// the merge is deterministic for any number of ranks and threads.
//
// Placement-aware: when the program has at least as many chips as there are
// ranks and its cores are in chip order (as the compiler and the synthetic
// generator lay them out), ranks get whole chips, so the spikes that cross
// ranks are exactly inter-chip messages. Within a rank, and when there are
// fewer chips than ranks, cores are split where the running cost crosses
// the next equal share.
#ifndef SDDPG_RUNTIME_PARTITION_H_
#define SDDPG_RUNTIME_PARTITION_H_

#include <cstdint>
#include <span>
#include <vector>

namespace sddpg::runtime {

struct CorePartition {
  int ranks = 1;
  int threads = 1;  // per rank
  // Share w = rank * threads + thread owns cores [core_begin[w], core_begin[w + 1]).
  std::vector<std::uint32_t> core_begin;
  bool whole_chips = false;  // ranks were given whole chips

  int shares() const { return ranks * threads; }
  // The share owning core index k (Program.cores order).
  std::uint32_t ShareOf(std::uint32_t k) const;
};

// cost[k]: the relative work of core k (the engine uses compartments plus
// half its synapses); chip[k]: its chip. ranks, threads >= 1. Shares may be
// empty when there are fewer cores than shares.
CorePartition PartitionCores(std::span<const std::uint64_t> cost, std::span<const int> chip,
                             int ranks, int threads);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_PARTITION_H_
