// The navigation task as a reinforcement-learning environment: the nav
// library's simulator (world, lidar, observation, differential drive) with
// the reward of SDDPG.md 5, built only on the public nav API.
//
// One step: the action pair in [0, 1] becomes wheel speeds (SDDPG.md 3), the
// robot moves for one control period (the exact arc, as sim::DiffDriveRobot
// with no velocity lag), the lidar observes, and the reward is
//   +30 if the goal distance is below 0.5 m (terminal, success),
//   -20 if an obstacle is closer than 0.35 m (terminal, collision),
//   15 (d(t-1) - d(t)) otherwise.
// The reference measured the obstacle distance as the minimum lidar range;
// this environment takes the exact distance from the robot centre to the
// nearest segment (what the lidar measures up to its noise and beam gaps).
// The robot state is held here rather than in a DiffDriveRobot so that a
// training state file can restore it exactly mid-episode.
#ifndef SDDPG_TRAINER_NAV_ENV_H_
#define SDDPG_TRAINER_NAV_ENV_H_

#include <array>
#include <cstdint>

#include "sddpg/sim/episodes.h"
#include "sddpg/sim/observation.h"
#include "sddpg/sim/simulator.h"
#include "sddpg/sim/world.h"

namespace sddpg::trainer {

inline constexpr int kCriticStateDim = 22;
inline constexpr int kActionDim = 2;

struct RewardConfig {
  double goal_distance_m = 0.5;
  double obstacle_distance_m = 0.35;
  double goal_reward = 30;
  double collision_reward = -20;
  double progress_gain = 15;
};

// The 22-value state of the critic and of ddpg.pt (SDDPG.md 1 and 5):
// g_dir / pi (signed), min(0.3 / g_dis, 1), |v| / 0.5, w / 2 (signed, clipped
// to [-1, 1]), then the 18 scan terms; derived from the 24 probabilities and
// the signed goal direction.
std::array<float, kCriticStateDim> CriticState(const sim::Observation& observation,
                                               const std::array<float, sim::kNetworkInputs>& p);

enum class StepOutcome { kRunning, kSuccess, kCollision };

struct NavEnvState {
  sim::Pose pose;
  double linear_mps = 0, angular_radps = 0;
  sim::Vec2 goal;
  double goal_distance_m = 0;
  std::array<float, sim::kNetworkInputs> probabilities{};
  std::array<float, kCriticStateDim> critic_state{};
};

class NavTrainingEnv {
 public:
  NavTrainingEnv(const sim::World& world, const sim::SimConfig& sim, const RewardConfig& reward);

  // Places the robot at the episode's start, at rest, and observes.
  void Reset(const sim::EpisodeSpec& spec, std::uint64_t lidar_seed);
  // One control period with the action pair (each clipped to [0, 1]).
  StepOutcome Step(float left_action, float right_action, std::uint64_t lidar_seed, double* reward);

  const NavEnvState& state() const { return state_; }
  void set_state(const NavEnvState& state) { state_ = state; }
  const sim::Simulator& simulator() const { return sim_; }

 private:
  void Observe(std::uint64_t lidar_seed);
  sim::Simulator sim_;
  RewardConfig reward_;
  NavEnvState state_;
};

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_NAV_ENV_H_
