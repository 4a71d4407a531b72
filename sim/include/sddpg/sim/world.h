// The 2-D obstacle map of a Gazebo world: the static models' collision
// geometry, cut at the ground plane, as a set of line segments.
//
// Reads SDF 1.4 to 1.6 (<sdf version>). For every static <model> (nested
// models too), each <link>/<collision>/<geometry> contributes:
//   <polyline>  a closed polygon through its <point>s (x y, collision frame);
//   <box>       the rectangle size.x by size.y centred on the collision frame;
//   <cylinder>, <sphere>  a regular polygon circumscribing the circle
//               (kCirclePolygonSides sides), so the obstacle is never smaller
//               than the real one;
//   <plane>     nothing (the ground).
// Poses compose as model * link * collision (SDF 1.4-1.6 semantics when no
// frame attribute is given); only x, y and yaw matter in 2-D, and a pose with
// roll or pitch is refused rather than projected wrongly. Non-static models
// (SDDPG's `target` goal marker) are not obstacles and are skipped, as are
// <include>d models (sun, ground_plane) whose files we do not have.
#ifndef SDDPG_SIM_WORLD_H_
#define SDDPG_SIM_WORLD_H_

#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"

namespace sddpg::sim {

inline constexpr int kCirclePolygonSides = 32;

struct Vec2 {
  double x = 0;
  double y = 0;
};

struct Segment {
  Vec2 a;
  Vec2 b;
};

// One static obstacle model and the segments it contributed.
struct WorldModel {
  std::string name;
  int first_segment = 0;
  int num_segments = 0;
};

struct World {
  std::string source;
  std::vector<Segment> segments;
  std::vector<WorldModel> models;  // static models with at least one segment
  // Bounding box of all segments (zero when there are none).
  Vec2 min;
  Vec2 max;
};

// `source_name` is used in messages ("training_worlds.world:52: ...").
StatusOr<World> ParseWorldSdf(std::string_view xml, const std::string& source_name);
StatusOr<World> ReadWorldFile(const std::string& path);

// Distance from p to the segment s.
double PointSegmentDistance(Vec2 p, const Segment& s);

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_WORLD_H_
