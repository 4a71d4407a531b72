// The TurtleBot2 as the simulator drives it: a differential drive stepped at
// the control rate (SDDPG.md 3).
#ifndef SDDPG_SIM_ROBOT_H_
#define SDDPG_SIM_ROBOT_H_

#include "sddpg/sim/lidar.h"

namespace sddpg::sim {

struct RobotConfig {
  double step_s = 0.1;         // 10 Hz control
  double wheel_base_m = 0.25;  // angular = (right - left) / 0.25
  // First-order lag of the achieved (v, w) towards the command, time constant
  // in seconds; 0 = the command is achieved at once (the default).
  double velocity_lag_s = 0.0;
};

// Pose after moving for `dt` at constant (v, w): the exact arc (a straight
// line when w is 0).
Pose IntegrateArc(const Pose& pose, double v, double w, double dt);

class DiffDriveRobot {
 public:
  explicit DiffDriveRobot(const RobotConfig& config = {}) : config_(config) {}
  void Reset(const Pose& pose);
  // One control step from wheel speeds (m/s). Returns the distance travelled.
  double Step(double left_mps, double right_mps);

  const Pose& pose() const { return pose_; }
  double linear_mps() const { return v_; }
  double angular_radps() const { return w_; }
  const RobotConfig& config() const { return config_; }

 private:
  RobotConfig config_;
  Pose pose_;
  double v_ = 0, w_ = 0;
};

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_ROBOT_H_
