#include "sddpg/trainer/nav_env.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sddpg/sim/robot.h"

namespace sddpg::trainer {

std::array<float, kCriticStateDim> CriticState(const sim::Observation& observation,
                                               const std::array<float, sim::kNetworkInputs>& p) {
  std::array<float, kCriticStateDim> s{};
  s[0] = static_cast<float>(std::clamp(
      sim::GoalDirection(observation.pose, observation.goal) / std::numbers::pi, -1.0, 1.0));
  s[1] = p[2];
  s[2] = p[3];
  s[3] = static_cast<float>(std::clamp(observation.angular_radps / 2.0, -1.0, 1.0));
  for (int k = 0; k < sim::kScanInputs; ++k) s[4 + k] = p[6 + k];
  return s;
}

NavTrainingEnv::NavTrainingEnv(const sim::World& world, const sim::SimConfig& sim,
                               const RewardConfig& reward)
    : sim_(world, sim), reward_(reward) {}

void NavTrainingEnv::Observe(std::uint64_t lidar_seed) {
  Xoshiro256 rng(lidar_seed);
  const sim::Observation obs =
      sim_.Observe(state_.pose, state_.linear_mps, state_.angular_radps, state_.goal, &rng);
  state_.probabilities = sim::ObservationToProbabilities(obs);
  state_.critic_state = CriticState(obs, state_.probabilities);
  state_.goal_distance_m = sim::GoalDistance(state_.pose, state_.goal);
}

void NavTrainingEnv::Reset(const sim::EpisodeSpec& spec, std::uint64_t lidar_seed) {
  state_ = NavEnvState{};
  state_.pose = spec.start;
  state_.goal = spec.goal;
  Observe(lidar_seed);
}

StepOutcome NavTrainingEnv::Step(float left_action, float right_action, std::uint64_t lidar_seed,
                                 double* reward) {
  const sim::SimConfig& sim = sim_.config();
  constexpr double kMin = 0.05, kMax = 0.5;  // SDDPG.md 3 wheel speeds
  const double left = std::clamp<double>(left_action, 0, 1) * (kMax - kMin) + kMin;
  const double right = std::clamp<double>(right_action, 0, 1) * (kMax - kMin) + kMin;
  state_.linear_mps = (left + right) / 2;
  state_.angular_radps = (right - left) / sim.robot.wheel_base_m;
  state_.pose =
      sim::IntegrateArc(state_.pose, state_.linear_mps, state_.angular_radps, sim.robot.step_s);
  const double previous = state_.goal_distance_m;
  Observe(lidar_seed);
  if (state_.goal_distance_m < reward_.goal_distance_m) {
    *reward = reward_.goal_reward;
    return StepOutcome::kSuccess;
  }
  if (std::isfinite(sim_.index().NearestWithin({state_.pose.x, state_.pose.y},
                                               reward_.obstacle_distance_m))) {
    *reward = reward_.collision_reward;
    return StepOutcome::kCollision;
  }
  *reward = reward_.progress_gain * (previous - state_.goal_distance_m);
  return StepOutcome::kRunning;
}

}  // namespace sddpg::trainer
