// nav-eval's episodes over --threads N: each thread owns one controller (its
// own backend and emulator), takes the next episode in order from a shared
// counter, and writes its result into that episode's slot. Every episode is
// reseeded from (run seed, episode index) alone, so the results, in episode
// order, are identical to the serial run for any N.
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
#include "sddpg/sim/simulator.h"

namespace sddpg::nav {

// Called on the caller's thread after each finished episode, in the order
// they finish (a progress line; the results are not final until return).
using EpisodeProgress = std::function<void(int done, int total)>;

// controllers.size() threads (the caller's is one). The first error of any
// episode (in episode order) is returned and the other threads stop early.
StatusOr<std::vector<sim::EpisodeResult>> RunEpisodesInParallel(
    const sim::Simulator& simulator, std::span<const sim::EpisodeSpec> episodes,
    std::span<const std::unique_ptr<SanNavController>> controllers, std::uint64_t run_seed,
    const EpisodeProgress& progress);

}  // namespace sddpg::nav

#endif  // SDDPG_NAV_PARALLEL_EPISODES_H_
