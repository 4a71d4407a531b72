#include "parallel_episodes.h"

#include <atomic>
#include <mutex>
#include <optional>
#include <thread>

namespace sddpg::nav {

StatusOr<std::vector<sim::EpisodeResult>> RunEpisodesInParallel(
    const sim::Simulator& simulator, std::span<const sim::EpisodeSpec> episodes,
    std::span<const std::unique_ptr<SanNavController>> controllers, std::uint64_t run_seed,
    const EpisodeProgress& progress) {
  const int total = static_cast<int>(episodes.size());
  std::vector<std::optional<StatusOr<sim::EpisodeResult>>> slots(episodes.size());
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::atomic<bool> failed{false};
  auto work = [&](SanNavController& controller) {
    for (;;) {
      const int n = next.fetch_add(1);
      if (n >= total || failed.load()) return;
      slots[static_cast<std::size_t>(n)].emplace(
          simulator.RunEpisode(episodes[static_cast<std::size_t>(n)], controller,
                               sim::EpisodeSeed(run_seed, n), nullptr));
      if (!slots[static_cast<std::size_t>(n)]->ok()) failed.store(true);
      done.fetch_add(1);
    }
  };
  std::vector<std::thread> threads;
  for (std::size_t t = 1; t < controllers.size(); ++t) {
    threads.emplace_back(work, std::ref(*controllers[t]));
  }
  // The caller's thread runs episodes too and reports progress between them.
  int reported = 0;
  for (;;) {
    const int n = next.fetch_add(1);
    if (n < total && !failed.load()) {
      slots[static_cast<std::size_t>(n)].emplace(
          simulator.RunEpisode(episodes[static_cast<std::size_t>(n)], *controllers[0],
                               sim::EpisodeSeed(run_seed, n), nullptr));
      if (!slots[static_cast<std::size_t>(n)]->ok()) failed.store(true);
      done.fetch_add(1);
    }
    const int now = done.load();
    if (progress && now != reported) progress(reported = now, total);
    if (n >= total || failed.load()) break;
  }
  for (std::thread& t : threads) t.join();
  if (progress && done.load() != reported) progress(done.load(), total);

  std::vector<sim::EpisodeResult> results;
  results.reserve(episodes.size());
  for (auto& slot : slots) {
    if (!slot.has_value()) continue;  // not started after an earlier failure
    if (!slot->ok()) return slot->status();
    results.push_back(std::move(**slot));
  }
  return results;
}

}  // namespace sddpg::nav
