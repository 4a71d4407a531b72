#include "parallel_episodes.h"

#include <atomic>
#include <optional>
#include <string>
#include <thread>

#include "sddpg/base/text_format.h"

namespace sddpg::nav {

EpisodeBatch RunEpisodesInParallel(const sim::Simulator& simulator,
                                   std::span<const sim::EpisodeSpec> episodes,
                                   std::span<const int> indices,
                                   std::span<const std::unique_ptr<SanNavController>> controllers,
                                   std::uint64_t run_seed, const EpisodeProgress& progress) {
  const int total = static_cast<int>(indices.size());
  std::vector<std::optional<StatusOr<sim::EpisodeResult>>> slots(indices.size());
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::atomic<bool> failed{false};
  // Runs slot j (episode indices[j]); false when there is none left to run.
  auto run_one = [&](SanNavController& controller) {
    const int j = next.fetch_add(1);
    if (j >= total || failed.load()) return false;
    const int n = indices[static_cast<std::size_t>(j)];
    slots[static_cast<std::size_t>(j)].emplace(simulator.RunEpisode(
        episodes[static_cast<std::size_t>(n)], controller, sim::EpisodeSeed(run_seed, n), nullptr));
    if (!slots[static_cast<std::size_t>(j)]->ok()) failed.store(true);
    done.fetch_add(1);
    return true;
  };
  std::vector<std::thread> threads;
  for (std::size_t t = 1; t < controllers.size(); ++t) {
    threads.emplace_back([&, t] {
      while (run_one(*controllers[t])) {
      }
    });
  }
  // The caller's thread runs episodes too and reports progress between them.
  int reported = 0;
  for (;;) {
    const bool ran = run_one(*controllers[0]);
    const int now = done.load();
    if (progress && now != reported) progress(reported = now, total);
    if (!ran) break;
  }
  for (std::thread& t : threads) t.join();
  if (progress && done.load() != reported) progress(done.load(), total);

  // Slots are handed out in order, so every slot before the first failed
  // one ran; those after it may not have.
  EpisodeBatch batch;
  batch.results.reserve(indices.size());
  for (std::size_t j = 0; j < slots.size(); ++j) {
    if (!slots[j].has_value()) break;
    if (!slots[j]->ok()) {
      batch.status = slots[j]->status();
      batch.failed = indices[j];
      break;
    }
    batch.results.push_back(std::move(**slots[j]));
  }
  return batch;
}

std::vector<int> EpisodesOfRank(int count, int rank, int ranks) {
  std::vector<int> mine;
  for (int n = rank; n < count; n += ranks) mine.push_back(n);
  return mine;
}

void PackEpisodes(const EpisodeBatch& batch, runtime::WordWriter& out) {
  runtime::WriteStatus(out, batch.status);
  out.I32(batch.failed);
  out.U32(static_cast<std::uint32_t>(batch.results.size()));
  for (const sim::EpisodeResult& r : batch.results) {
    out.U32(static_cast<std::uint32_t>(r.outcome));
    out.I32(r.steps);
    out.F64(r.path_m);
    out.F64(r.time_s);
    out.F64(r.energy_uj);
    out.U32(static_cast<std::uint32_t>(r.route.size()));
    for (const sim::Vec2& p : r.route) {
      out.F64(p.x);
      out.F64(p.y);
    }
  }
}

EpisodeBatch UnpackEpisodes(const std::vector<std::vector<std::uint32_t>>& ranks, int count) {
  const int n_ranks = static_cast<int>(ranks.size());
  std::vector<std::optional<sim::EpisodeResult>> slots(static_cast<std::size_t>(count));
  EpisodeBatch out;
  for (int r = 0; r < n_ranks; ++r) {
    runtime::WordReader in(ranks[static_cast<std::size_t>(r)]);
    Status status = runtime::ReadStatus(in);
    const int failed = in.I32();
    const std::uint32_t results = in.U32();
    const std::vector<int> mine = EpisodesOfRank(count, r, n_ranks);
    if (results > mine.size()) {
      return {{},
              InternalError(Cat("MPI rank ", r, " sent ", results, " episodes of ", mine.size())),
              -1};
    }
    for (std::uint32_t j = 0; j < results; ++j) {
      sim::EpisodeResult e;
      const std::uint32_t outcome = in.U32();
      if (outcome > static_cast<std::uint32_t>(sim::Outcome::kTimeout)) {
        return {{}, InternalError(Cat("MPI rank ", r, " sent outcome ", outcome)), -1};
      }
      e.outcome = static_cast<sim::Outcome>(outcome);
      e.steps = in.I32();
      e.path_m = in.F64();
      e.time_s = in.F64();
      e.energy_uj = in.F64();
      const std::uint32_t points = in.U32();
      if (!in.status().ok()) break;
      for (std::uint32_t k = 0; k < points && in.status().ok(); ++k) {
        const double x = in.F64();
        e.route.push_back({x, in.F64()});
      }
      slots[static_cast<std::size_t>(mine[j])] = std::move(e);
    }
    if (!in.status().ok()) return {{}, in.status().WithContext(Cat("MPI rank ", r)), -1};
    if (!status.ok() && (out.failed < 0 || failed < out.failed)) {
      out.status = std::move(status);
      out.failed = failed;
    }
  }
  // Episodes in order, up to the first that failed on any rank.
  const int end = out.failed >= 0 ? out.failed : count;
  for (int n = 0; n < end; ++n) {
    if (!slots[static_cast<std::size_t>(n)].has_value()) {
      return {{}, InternalError(Cat("episode ", n, " came back from no MPI rank")), -1};
    }
    out.results.push_back(std::move(*slots[static_cast<std::size_t>(n)]));
  }
  return out;
}

}  // namespace sddpg::nav
