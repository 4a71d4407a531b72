#include "sddpg/sim/robot.h"

#include <cmath>
#include <numbers>

namespace sddpg::sim {

Pose IntegrateArc(const Pose& p, double v, double w, double dt) {
  const double yaw = p.yaw + w * dt;
  Pose out{p.x, p.y, std::remainder(yaw, 2 * std::numbers::pi)};
  // Below this turn the arc and the chord agree to far better than the
  // rounding of v / w, which blows up as w -> 0.
  if (std::abs(w * dt) < 1e-9) {
    out.x += v * dt * std::cos(p.yaw);
    out.y += v * dt * std::sin(p.yaw);
  } else {
    const double r = v / w;
    out.x += r * (std::sin(yaw) - std::sin(p.yaw));
    out.y -= r * (std::cos(yaw) - std::cos(p.yaw));
  }
  return out;
}

void DiffDriveRobot::Reset(const Pose& pose) {
  pose_ = pose;
  v_ = 0;
  w_ = 0;
}

double DiffDriveRobot::Step(double left_mps, double right_mps) {
  const double v_cmd = (left_mps + right_mps) / 2;
  const double w_cmd = (right_mps - left_mps) / config_.wheel_base_m;
  if (config_.velocity_lag_s > 0) {
    // The exact discretisation of dv/dt = (v_cmd - v) / tau over one step.
    const double alpha = 1 - std::exp(-config_.step_s / config_.velocity_lag_s);
    v_ += alpha * (v_cmd - v_);
    w_ += alpha * (w_cmd - w_);
  } else {
    v_ = v_cmd;
    w_ = w_cmd;
  }
  pose_ = IntegrateArc(pose_, v_, w_, config_.step_s);
  // Arc length |v| dt; the chord would undercount sharp turns.
  return std::abs(v_) * config_.step_s;
}

}  // namespace sddpg::sim
