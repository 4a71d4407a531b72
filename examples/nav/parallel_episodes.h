// nav-eval's episodes over --threads N and MPI ranks. Within a process each
// thread owns one controller (its own backend and emulator), takes the next
// of the process's episodes in order from a shared counter, and writes its
// result into that episode's slot. Under mpirun every rank runs the
// episodes n with n % ranks == rank (EpisodesOfRank); rank 0 gathers the
// results (PackEpisodes / UnpackEpisodes) and puts them back in episode
// order. Every episode is reseeded from (run seed, episode index) alone, so
// the results, in episode order, are identical to the serial run for any
// number of threads and ranks.
#ifndef SDDPG_NAV_PARALLEL_EPISODES_H_
#define SDDPG_NAV_PARALLEL_EPISODES_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/nav/evaluation.h"
#include "sddpg/nav/nav_controller.h"
#include "sddpg/runtime/distributed_words.h"
#include "sddpg/sim/simulator.h"

namespace sddpg::nav {

// Called on the caller's thread after each finished episode, in the order
// they finish (a progress line; the results are not final until return).
using EpisodeProgress = std::function<void(int done, int total)>;

// The episodes `indices` (global indices into `episodes`, ascending) run on
// controllers.size() threads (the caller's is one).
struct EpisodeBatch {
  // results[j] is episode indices[j], for j before `failed` (all when OK).
  std::vector<sim::EpisodeResult> results;
  Status status;    // the first error in episode order, OK if none
  int failed = -1;  // the global index of the episode that failed, or -1
};
EpisodeBatch RunEpisodesInParallel(const sim::Simulator& simulator,
                                   std::span<const sim::EpisodeSpec> episodes,
                                   std::span<const int> indices,
                                   std::span<const std::unique_ptr<SanNavController>> controllers,
                                   std::uint64_t run_seed, const EpisodeProgress& progress);

// The episodes of `rank` of `ranks`: n = rank, rank + ranks, ... below
// `count` (interleaved, so that each rank gets a like mix of short and long
// episodes).
std::vector<int> EpisodesOfRank(int count, int rank, int ranks);

void PackEpisodes(const EpisodeBatch& batch, runtime::WordWriter& out);

// Rank 0: every rank's packed batch (GatherWords order) back into one batch
// of all `count` episodes in episode order, or the first error in episode
// order over all ranks.
EpisodeBatch UnpackEpisodes(const std::vector<std::vector<std::uint32_t>>& ranks, int count);

}  // namespace sddpg::nav

#endif  // SDDPG_NAV_PARALLEL_EPISODES_H_
