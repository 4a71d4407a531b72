// Robot observation -> the SAN's 24 input probabilities (SDDPG.md 2).
#ifndef SDDPG_SIM_OBSERVATION_H_
#define SDDPG_SIM_OBSERVATION_H_

#include <array>
#include <span>

#include "sddpg/sim/lidar.h"

namespace sddpg::sim {

inline constexpr int kNetworkInputs = 24;

struct Observation {
  Pose pose;
  Vec2 goal;
  double linear_mps = 0;                     // achieved, as the odometry reports it
  double angular_radps = 0;                  // achieved, counter-clockwise positive
  std::array<double, kScanInputs> scan_m{};  // FrontChunks order, metres
};

// Angle from the robot's heading to the goal, wrapped to [-pi, pi]
// (positive: goal to the left).
double GoalDirection(const Pose& pose, Vec2 goal);
double GoalDistance(const Pose& pose, Vec2 goal);

// 0: max(g_dir, 0)/pi   1: max(-g_dir, 0)/pi   2: min(0.3/g_dis, 1)
// 3: |v|/0.5   4: max(w, 0)/2   5: max(-w, 0)/2   6..23: clip(0.35/r, 0, 1)
// Every value is clipped to [0, 1].
std::array<float, kNetworkInputs> ObservationToProbabilities(const Observation& obs);

// The deep DDPG actor's and critic's 22-value state (SDDPG.md 1 and 5), with
// angles and speeds not split by sign:
// 0: g_dir/pi   1: min(0.3/g_dis, 1)   2: |v|/0.5   3: w/2 (signed)
// 4..21: clip(0.35/r, 0, 1). Signed values are clipped to [-1, 1], the rest
// to [0, 1].
inline constexpr int kDdpgStateInputs = 22;
std::array<float, kDdpgStateInputs> ObservationToDdpgState(const Observation& obs);
// The same state from the 24 probabilities: g_dir/pi = p0 - p1 and
// w/2 = p4 - p5 (one of each pair is 0), the rest copied. Exact, because the
// robot's |w| never exceeds 2 rad/s (1.8 at most), so the 24-value clip loses
// nothing.
std::array<float, kDdpgStateInputs> ProbabilitiesToDdpgState(std::span<const float> p);

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_OBSERVATION_H_
