#include "sddpg/sim/episodes.h"

#include <charconv>
#include <cmath>
#include <numbers>

#include "sddpg/base/file_util.h"
#include "sddpg/base/random.h"

namespace sddpg::sim {
namespace {

constexpr int kMaxAttemptsPerEpisode = 100000;
constexpr std::uint64_t kMaxEpisodesFileBytes = 256ull << 20;
constexpr std::string_view kHeader = "start_x,start_y,start_yaw,goal_x,goal_y";

std::string Shortest(double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : "nan";
}

}  // namespace

StatusOr<TrainingEnv> GetTrainingEnv(int env) {
  switch (env) {
    case 1:
      return TrainingEnv{1, {4, 4}, {12, 12}, true, {8, 8}, 1.0};
    case 2:
      return TrainingEnv{2, {5.75, -11}, {10.25, -5}, false, {}, 3.0};
    case 3:
      return TrainingEnv{3, {-9.75, -9}, {-6.25, -7}, false, {}, 1.0};
    case 4:
      return TrainingEnv{4, {-14, 2}, {-2, 14}, false, {}, 5.0};
    default:
      return InvalidArgumentError("training environment " + std::to_string(env) +
                                  " does not exist (expected 1, 2, 3 or 4)");
  }
}

StatusOr<std::vector<EpisodeSpec>> GenerateEpisodes(const SegmentIndex& index,
                                                    const TrainingEnv& env, int count,
                                                    std::uint64_t seed) {
  if (count < 0 || count > kMaxEpisodes) {
    return InvalidArgumentError("episode count " + std::to_string(count) + " is outside 0.." +
                                std::to_string(kMaxEpisodes));
  }
  // Different environments get different streams for the same seed.
  Xoshiro256 rng(seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(env.id));
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * rng.NextUniform(); };
  auto free_point = [&](Vec2* p) {
    for (int k = 0; k < kMaxAttemptsPerEpisode; ++k) {
      *p = {uniform(env.box_min.x, env.box_max.x), uniform(env.box_min.y, env.box_max.y)};
      if (!std::isfinite(index.NearestWithin(*p, kObstacleClearanceM))) return true;
    }
    return false;
  };
  std::vector<EpisodeSpec> out;
  out.reserve(count);
  for (int n = 0; n < count; ++n) {
    EpisodeSpec e;
    bool placed = false;
    for (int k = 0; k < kMaxAttemptsPerEpisode && !placed; ++k) {
      Vec2 start = env.start;
      if (!env.fixed_start && !free_point(&start)) break;
      Vec2 goal;
      if (!free_point(&goal)) break;
      if (std::hypot(goal.x - start.x, goal.y - start.y) < env.min_separation_m) continue;
      e.start = {start.x, start.y, uniform(-std::numbers::pi, std::numbers::pi)};
      e.goal = goal;
      placed = true;
    }
    if (!placed) {
      return ResourceExhaustedError("env " + std::to_string(env.id) + ": could not place episode " +
                                    std::to_string(n) + " (a start and goal " +
                                    std::to_string(env.min_separation_m) +
                                    " m apart, each 0.5 m from obstacles) in the sampling box");
    }
    out.push_back(e);
  }
  return out;
}

StatusOr<std::vector<EpisodeSpec>> ParseEpisodesCsv(std::string_view text,
                                                    const std::string& source_name) {
  if (text.starts_with("\xEF\xBB\xBF")) text.remove_prefix(3);
  std::vector<EpisodeSpec> out;
  std::size_t pos = 0;
  int line_no = 0;
  bool blank_seen = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (line.ends_with('\r')) line.remove_suffix(1);
    const std::string where = source_name + ":" + std::to_string(line_no);
    if (line_no == 1) {
      if (line != kHeader) {
        return InvalidArgumentError(where + ": expected the header \"" + std::string(kHeader) +
                                    "\", found \"" + std::string(line.substr(0, 80)) + "\"");
      }
      continue;
    }
    if (line.empty()) {
      blank_seen = true;
      continue;
    }
    if (blank_seen) return InvalidArgumentError(where + ": row after a blank line");
    if (out.size() >= kMaxEpisodes) {
      return ResourceExhaustedError(where + ": more than " + std::to_string(kMaxEpisodes) +
                                    " episodes");
    }
    double v[5];
    std::size_t field_start = 0;
    for (int col = 0; col < 5; ++col) {
      std::size_t comma = line.find(',', field_start);
      if (col == 4) {
        if (comma != std::string_view::npos) {
          return InvalidArgumentError(where + ":6: expected 5 fields, found more");
        }
        comma = line.size();
      } else if (comma == std::string_view::npos) {
        return InvalidArgumentError(where + ":" + std::to_string(col + 1) +
                                    ": expected 5 fields, found " + std::to_string(col + 1));
      }
      const std::string_view field = line.substr(field_start, comma - field_start);
      const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), v[col]);
      if (field.empty() || ec != std::errc() || ptr != field.data() + field.size() ||
          !std::isfinite(v[col])) {
        return InvalidArgumentError(where + ":" + std::to_string(col + 1) +
                                    ": expected a finite number, found \"" +
                                    std::string(field.substr(0, 40)) + "\"");
      }
      field_start = comma + 1;
    }
    out.push_back({{v[0], v[1], v[2]}, {v[3], v[4]}});
  }
  if (line_no == 0) return OutOfRangeError(source_name + ": empty file (expected a header)");
  return out;
}

StatusOr<std::vector<EpisodeSpec>> ReadEpisodesCsv(const std::string& path) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes,
                   ReadFileBytes(path, kMaxEpisodesFileBytes));
  return ParseEpisodesCsv(
      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path);
}

std::string FormatEpisodesCsv(const std::vector<EpisodeSpec>& episodes) {
  std::string out(kHeader);
  out += '\n';
  for (const EpisodeSpec& e : episodes) {
    out += Shortest(e.start.x) + "," + Shortest(e.start.y) + "," + Shortest(e.start.yaw) + "," +
           Shortest(e.goal.x) + "," + Shortest(e.goal.y) + "\n";
  }
  return out;
}

}  // namespace sddpg::sim
