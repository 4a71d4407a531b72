#include "sddpg/sim/simulator.h"

#include <array>
#include <cmath>
#include <optional>
#include <string>

namespace sddpg::sim {

std::string_view OutcomeName(Outcome outcome) {
  switch (outcome) {
    case Outcome::kSuccess:
      return "success";
    case Outcome::kCollision:
      return "collision";
    case Outcome::kTimeout:
      return "timeout";
  }
  return "unknown";
}

Simulator::Simulator(const World& world, const SimConfig& config)
    : index_(world), lidar_(index_, config.lidar), config_(config) {}

Observation Simulator::Observe(const Pose& pose, double linear_mps, double angular_radps, Vec2 goal,
                               Xoshiro256* lidar_rng) const {
  std::array<double, kLidarBeams> ranges;
  lidar_.Scan(pose, lidar_rng, &ranges);
  Observation obs;
  obs.pose = pose;
  obs.goal = goal;
  obs.linear_mps = linear_mps;
  obs.angular_radps = angular_radps;
  obs.scan_m = FrontChunks(ChunkMedians(ranges));
  return obs;
}

std::uint64_t EpisodeSeed(std::uint64_t run_seed, int episode) {
  // SplitMix64's finaliser: nearby (seed, episode) pairs give unrelated seeds.
  std::uint64_t z = run_seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(episode) + 1;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

StatusOr<EpisodeResult> Simulator::RunEpisode(const EpisodeSpec& spec, Driver& driver,
                                              std::uint64_t seed,
                                              std::vector<float>* states) const {
  RETURN_IF_ERROR(driver.Reset(seed));
  Xoshiro256 lidar_rng(seed ^ 0x11da4ull);
  DiffDriveRobot robot(config_.robot);
  robot.Reset(spec.start);
  EpisodeResult result;
  result.route.push_back({spec.start.x, spec.start.y});
  auto classify = [&](const Pose& p) -> std::optional<Outcome> {
    if (std::isfinite(index_.NearestWithin({p.x, p.y}, config_.collision_distance_m))) {
      return Outcome::kCollision;
    }
    if (GoalDistance(p, spec.goal) < config_.success_distance_m) return Outcome::kSuccess;
    return std::nullopt;
  };
  std::optional<Outcome> outcome = classify(spec.start);
  while (!outcome && result.steps < config_.max_steps) {
    const Observation obs =
        Observe(robot.pose(), robot.linear_mps(), robot.angular_radps(), spec.goal, &lidar_rng);
    DriveCommand cmd;
    if (Status s = driver.Drive(obs, config_.robot.step_s, &cmd); !s.ok()) {
      return s.WithContext("step " + std::to_string(result.steps));
    }
    if (states != nullptr) {
      const std::span<const float> p = driver.last_inputs();
      states->insert(states->end(), p.begin(), p.end());
    }
    result.path_m += robot.Step(cmd.left_mps, cmd.right_mps);
    result.energy_uj += cmd.energy_uj;
    ++result.steps;
    result.route.push_back({robot.pose().x, robot.pose().y});
    outcome = classify(robot.pose());
  }
  result.outcome = outcome.value_or(Outcome::kTimeout);
  // steps / rate is exact for 10 Hz where steps * 0.1 is not (3 * 0.1 != 0.3).
  const double rate_hz = 1.0 / config_.robot.step_s;
  result.time_s = std::abs(rate_hz - std::round(rate_hz)) < 1e-9
                      ? result.steps / std::round(rate_hz)
                      : result.steps * config_.robot.step_s;
  return result;
}

}  // namespace sddpg::sim
