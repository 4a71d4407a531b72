// Lidar scans per second in the SDDPG training world: the gridded index
// against a brute-force scan over every segment. Results: docs/PERFORMANCE.md.
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "sddpg/sim/lidar.h"
#include "sddpg/sim/world.h"

namespace {

using sddpg::sim::Pose;

const sddpg::sim::World* TrainingWorld() {
  static const auto world = [] {
    const char* env = std::getenv("SDDPG_REFERENCE_DIR");
    const std::filesystem::path dir = env ? env : SDDPG_REFERENCE_DIR;
    return sddpg::sim::ReadWorldFile((dir / "training_worlds.world").string());
  }();
  return world.ok() ? &*world : nullptr;
}

std::vector<Pose> RandomPoses(const sddpg::sim::World& world) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(world.min.x, world.max.x), y(world.min.y, world.max.y),
      yaw(-3.14159, 3.14159);
  std::vector<Pose> poses(256);
  for (Pose& p : poses) p = {x(rng), y(rng), yaw(rng)};
  return poses;
}

void BM_LidarScan(benchmark::State& state) {
  const sddpg::sim::World* world = TrainingWorld();
  if (world == nullptr) {
    state.SkipWithError("training world not found (SDDPG_REFERENCE_DIR)");
    return;
  }
  const sddpg::sim::SegmentIndex index(*world, static_cast<double>(state.range(0)) / 10.0);
  const sddpg::sim::Lidar lidar(index, {});
  const std::vector<Pose> poses = RandomPoses(*world);
  sddpg::Xoshiro256 rng(1);
  std::array<double, sddpg::sim::kLidarBeams> ranges;
  std::size_t i = 0;
  for (auto _ : state) {
    lidar.Scan(poses[i++ % poses.size()], &rng, &ranges);
    benchmark::DoNotOptimize(ranges);
  }
  state.counters["scans_per_s"] =
      benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel("grid cell " + std::to_string(state.range(0) / 10.0) + " m");
}
BENCHMARK(BM_LidarScan)->Arg(5)->Arg(20);

void BM_LidarScanBruteForce(benchmark::State& state) {
  const sddpg::sim::World* world = TrainingWorld();
  if (world == nullptr) {
    state.SkipWithError("training world not found (SDDPG_REFERENCE_DIR)");
    return;
  }
  const sddpg::sim::SegmentIndex index(*world);
  const std::vector<Pose> poses = RandomPoses(*world);
  std::size_t i = 0;
  for (auto _ : state) {
    const Pose& p = poses[i++ % poses.size()];
    double sum = 0;
    for (int b = 0; b < sddpg::sim::kLidarBeams; ++b) {
      const double a = p.yaw + (b + 1) * 0.5 * 3.14159265358979 / 180.0;
      sum += index.CastBruteForce({p.x, p.y}, {std::cos(a), std::sin(a)}, 40.0);
    }
    benchmark::DoNotOptimize(sum);
  }
  state.counters["scans_per_s"] =
      benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_LidarScanBruteForce);

}  // namespace

BENCHMARK_MAIN();
