// The closed loop of the 2-D world (SDDPG.md 4): lidar + odometry -> a driver
// -> differential drive, episode by episode, classified as success,
// collision or timeout. What drives the robot (the emulated chip, the float
// SAN, the DDPG actor, a trainer's policy) is behind the Driver interface, so
// the simulator depends on nothing but base/.
#ifndef SDDPG_SIM_SIMULATOR_H_
#define SDDPG_SIM_SIMULATOR_H_

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "sddpg/base/random.h"
#include "sddpg/base/status.h"
#include "sddpg/sim/episodes.h"
#include "sddpg/sim/lidar.h"
#include "sddpg/sim/observation.h"
#include "sddpg/sim/robot.h"
#include "sddpg/sim/world.h"

namespace sddpg::sim {

// One control step's wheel speeds, and the energy the driver modelled for
// the inference behind them (0 where it models none).
struct DriveCommand {
  double left_mps = 0;
  double right_mps = 0;
  double energy_uj = 0;
};

class Driver {
 public:
  virtual ~Driver() = default;
  // Between episodes: restart the driver's random streams from `seed`.
  virtual Status Reset(std::uint64_t seed) = 0;
  // One control step of `period_s` seconds.
  virtual Status Drive(const Observation& observation, double period_s, DriveCommand* command) = 0;
  // The network inputs of the last Drive (what the policy saw).
  virtual std::span<const float> last_inputs() const = 0;
};

struct SimConfig {
  RobotConfig robot;
  LidarConfig lidar;
  double success_distance_m = 0.5;     // goal distance below this: success
  double collision_distance_m = 0.18;  // robot centre to any edge below this: collision
  int max_steps = 1000;                // then timeout
};

enum class Outcome { kSuccess, kCollision, kTimeout };
std::string_view OutcomeName(Outcome outcome);

struct EpisodeResult {
  Outcome outcome = Outcome::kTimeout;
  int steps = 0;  // control steps = inferences
  double path_m = 0;
  double time_s = 0;
  double energy_uj = 0;     // the driver's energy (modelled chip + calibrated host), summed
  std::vector<Vec2> route;  // start, then the pose after every step
};

class Simulator {
 public:
  Simulator(const World& world, const SimConfig& config);

  // The observation the robot has at `pose` with the given achieved speeds.
  Observation Observe(const Pose& pose, double linear_mps, double angular_radps, Vec2 goal,
                      Xoshiro256* lidar_rng) const;
  // Runs one episode from a fresh driver state (driver.Reset(seed)). Each
  // control step's network inputs (driver.last_inputs()) are appended to
  // `states` when not null.
  StatusOr<EpisodeResult> RunEpisode(const EpisodeSpec& spec, Driver& driver, std::uint64_t seed,
                                     std::vector<float>* states) const;

  const SegmentIndex& index() const { return index_; }
  const SimConfig& config() const { return config_; }

 private:
  SegmentIndex index_;
  Lidar lidar_;
  SimConfig config_;
};

// The seed of episode n of a run, so each episode's noise is independent of
// the ones before it (a subset replays identically).
std::uint64_t EpisodeSeed(std::uint64_t run_seed, int episode);

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_SIMULATOR_H_
