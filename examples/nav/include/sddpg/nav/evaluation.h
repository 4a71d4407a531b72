// The closed loop: lidar + odometry -> SanNavController -> differential drive,
// episode by episode (SDDPG.md 4), and the evaluation outputs of nav-eval
// (DESIGN.md "nav-eval").
#ifndef SDDPG_NAV_EVALUATION_H_
#define SDDPG_NAV_EVALUATION_H_

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/nav/episodes.h"
#include "sddpg/nav/lidar.h"
#include "sddpg/nav/nav_controller.h"
#include "sddpg/nav/robot.h"
#include "sddpg/nav/world.h"

namespace sddpg::nav {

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
  double energy_uj = 0;     // modelled chip + calibrated host energy, summed over inferences
  std::vector<Vec2> route;  // start, then the pose after every step
};

class Simulator {
 public:
  Simulator(const World& world, const SimConfig& config);

  // The observation the robot has at `pose` with the given achieved speeds.
  Observation Observe(const Pose& pose, double linear_mps, double angular_radps, Vec2 goal,
                      x86_host::Xoshiro256* lidar_rng) const;
  // Runs one episode from a fresh controller state (controller.reset(seed)).
  // Each inference's probabilities are appended to `states` when not null.
  StatusOr<EpisodeResult> RunEpisode(const EpisodeSpec& spec, SanNavController& controller,
                                     std::uint64_t seed, std::vector<float>* states) const;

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

struct EvalSummary {
  int success = 0, collision = 0, timeout = 0;
  double success_rate = 0;
  double mean_path_m_success = 0;
  double mean_time_s_success = 0;
  std::int64_t inferences = 0;
  double energy_uj = 0;
  bool energy_modelled = false;
};
EvalSummary Summarize(const std::vector<EpisodeResult>& results, bool energy_modelled);

// episodes.csv: episode,outcome,steps,path_m,time_s,energy_uj
std::string FormatResultsCsv(const std::vector<EpisodeResult>& results);
// summary.json; `extra` (a JSON object text, may be empty) is merged in for
// provenance (backend, model, world, seed, command).
std::string FormatSummaryJson(const EvalSummary& summary, const std::string& extra_json);
// Obstacles, starts (circles), goals (crosses) and each route coloured by
// outcome (success green, collision red, timeout orange).
std::string RoutesSvg(const World& world, const std::vector<EpisodeSpec>& specs,
                      const std::vector<EpisodeResult>& results);
// Per 1 m x 1 m cell: the fraction of the routes crossing it that succeeded.
std::string HeatmapSvg(const World& world, const std::vector<EpisodeResult>& results);

}  // namespace sddpg::nav

#endif  // SDDPG_NAV_EVALUATION_H_
