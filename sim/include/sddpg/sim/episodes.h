// Episodes: what one navigation trial is, how the SDDPG training
// environments sample them (SDDPG.md 4), and the EPISODES.csv file.
#ifndef SDDPG_SIM_EPISODES_H_
#define SDDPG_SIM_EPISODES_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/sim/lidar.h"

namespace sddpg::sim {

struct EpisodeSpec {
  Pose start;
  Vec2 goal;
};

// The four quadrants of training_worlds.world, numbered as SDDPG.md 4 numbers
// them (which is not how the file names its models: the file's env3* walls
// are env 1's empty room). Starts and goals are drawn uniformly from the
// sampling box, rejected when closer than 0.5 m to any obstacle or closer
// together than min_separation_m; yaw is uniform in [-pi, pi).
//   env 1: start fixed at (8, 8); goals in [4, 12]^2, >= 1 m away
//   env 2: starts and goals in x 5.75..10.25, y -11..-5, >= 3 m apart
//   env 3: starts and goals in x -9.75..-6.25, y -9..-7, >= 1 m apart
//   env 4: starts and goals in x -14..-2, y 2..14 (anywhere free), >= 5 m apart
struct TrainingEnv {
  int id = 0;
  Vec2 box_min, box_max;  // sampling box for goals (and starts unless fixed)
  bool fixed_start = false;
  Vec2 start;  // when fixed_start
  double min_separation_m = 0;
};
inline constexpr double kObstacleClearanceM = 0.5;
// InvalidArgument unless 1 <= env <= 4.
StatusOr<TrainingEnv> GetTrainingEnv(int env);

// `count` episodes of one environment, the same for the same seed. Fails
// (ResourceExhausted) if the free space is too small to place them.
StatusOr<std::vector<EpisodeSpec>> GenerateEpisodes(const SegmentIndex& index,
                                                    const TrainingEnv& env, int count,
                                                    std::uint64_t seed);

// EPISODES.csv: header "start_x,start_y,start_yaw,goal_x,goal_y" (metres,
// radians, world frame), one episode per row, finite numbers only. Errors
// name "source:line:column".
inline constexpr int kMaxEpisodes = 1000000;
StatusOr<std::vector<EpisodeSpec>> ParseEpisodesCsv(std::string_view text,
                                                    const std::string& source_name);
StatusOr<std::vector<EpisodeSpec>> ReadEpisodesCsv(const std::string& path);
std::string FormatEpisodesCsv(const std::vector<EpisodeSpec>& episodes);

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_EPISODES_H_
