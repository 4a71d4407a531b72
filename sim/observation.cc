#include "sddpg/sim/observation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace sddpg::sim {
namespace {
float Prob(double v) { return static_cast<float>(std::clamp(v, 0.0, 1.0)); }
}  // namespace

double GoalDirection(const Pose& pose, Vec2 goal) {
  const double bearing = std::atan2(goal.y - pose.y, goal.x - pose.x);
  // remainder() gives the representative in [-pi, pi] exactly, with no
  // drift for large accumulated yaws.
  return std::remainder(bearing - pose.yaw, 2 * std::numbers::pi);
}

double GoalDistance(const Pose& pose, Vec2 goal) {
  return std::hypot(goal.x - pose.x, goal.y - pose.y);
}

std::array<float, kNetworkInputs> ObservationToProbabilities(const Observation& obs) {
  std::array<float, kNetworkInputs> p{};
  const double dir = GoalDirection(obs.pose, obs.goal);
  const double dis = GoalDistance(obs.pose, obs.goal);
  // Written as branches, not max(-x, 0), which yields -0 for x = 0.
  p[0] = dir > 0 ? Prob(dir / std::numbers::pi) : 0.0f;
  p[1] = dir < 0 ? Prob(-dir / std::numbers::pi) : 0.0f;
  p[2] = dis > 0 ? Prob(0.3 / dis) : 1.0f;
  p[3] = Prob(std::abs(obs.linear_mps) / 0.5);
  p[4] = obs.angular_radps > 0 ? Prob(obs.angular_radps / 2.0) : 0.0f;
  p[5] = obs.angular_radps < 0 ? Prob(-obs.angular_radps / 2.0) : 0.0f;
  for (int k = 0; k < kScanInputs; ++k) {
    const double r = obs.scan_m[k];
    p[6 + k] = r > 0 ? Prob(0.35 / r) : 1.0f;
  }
  return p;
}

std::array<float, kDdpgStateInputs> ObservationToDdpgState(const Observation& obs) {
  std::array<float, kDdpgStateInputs> s{};
  const double dis = GoalDistance(obs.pose, obs.goal);
  s[0] = static_cast<float>(
      std::clamp(GoalDirection(obs.pose, obs.goal) / std::numbers::pi, -1.0, 1.0));
  s[1] = dis > 0 ? Prob(0.3 / dis) : 1.0f;
  s[2] = Prob(std::abs(obs.linear_mps) / 0.5);
  s[3] = static_cast<float>(std::clamp(obs.angular_radps / 2.0, -1.0, 1.0));
  for (int k = 0; k < kScanInputs; ++k) {
    const double r = obs.scan_m[k];
    s[4 + k] = r > 0 ? Prob(0.35 / r) : 1.0f;
  }
  return s;
}

std::array<float, kDdpgStateInputs> ProbabilitiesToDdpgState(std::span<const float> p) {
  std::array<float, kDdpgStateInputs> s{};
  s[0] = p[0] - p[1];
  s[1] = p[2];
  s[2] = p[3];
  s[3] = p[4] - p[5];
  for (int k = 0; k < kScanInputs; ++k) s[4 + k] = p[6 + k];
  return s;
}

}  // namespace sddpg::sim
