// The simulated lidar of SDDPG.md 2 and the spatial index it casts rays
// through.
//
// SegmentIndex is a uniform grid over the world's segments: each cell lists
// the segments whose (slightly inflated) bounding box touches it, and a ray
// walks the cells it crosses in order (Amanatides and Woo, 1987), stopping as
// soon as the nearest hit so far lies before the current cell's exit. A scan
// therefore tests the handful of segments near each beam instead of all of
// them, and gives exactly the ranges a brute-force scan gives, because both
// use the same ray-segment intersection and take the minimum over every
// segment the ray could reach first.
#ifndef SDDPG_SIM_LIDAR_H_
#define SDDPG_SIM_LIDAR_H_

#include <array>
#include <span>
#include <vector>

#include "sddpg/base/random.h"
#include "sddpg/sim/world.h"

namespace sddpg::sim {

struct Pose {
  double x = 0;
  double y = 0;
  double yaw = 0;  // rad, counter-clockwise from +x
};

// Distance along the ray origin + t (cos a, sin a), t >= 0, to segment s;
// +infinity when it misses. Shared by the index and the brute-force scan.
double RaySegmentDistance(Vec2 origin, Vec2 dir, const Segment& s);

class SegmentIndex {
 public:
  // `cell_m` is the grid pitch. The SDDPG worlds have few, long segments, so
  // empty cells dominate a ray's walk; 2 m measured fastest there (14 k
  // scans/s against 9 k at 0.5 m and 2.4 k brute force, one core, -O2).
  explicit SegmentIndex(const World& world, double cell_m = 2.0);

  // Nearest hit along the ray within max_range; +infinity if none.
  double Cast(Vec2 origin, Vec2 dir, double max_range) const;
  // The same by testing every segment (the yardstick for tests).
  double CastBruteForce(Vec2 origin, Vec2 dir, double max_range) const;
  // Distance from p to the nearest segment if it is below `radius`, else
  // +infinity.
  double NearestWithin(Vec2 p, double radius) const;

  const std::vector<Segment>& segments() const { return segments_; }

 private:
  int CellX(double x) const;
  int CellY(double y) const;
  std::vector<Segment> segments_;
  double cell_ = 0.5;
  Vec2 origin_;  // lower-left corner of cell (0, 0)
  int nx_ = 0, ny_ = 0;
  std::vector<int> cell_start_;  // nx * ny + 1 offsets into cell_items_
  std::vector<int> cell_items_;
};

inline constexpr int kLidarBeams = 720;
inline constexpr int kLidarChunks = 36;
inline constexpr int kBeamsPerChunk = kLidarBeams / kLidarChunks;
inline constexpr int kScanInputs = 18;

struct LidarConfig {
  double min_range_m = 0.15;
  double max_range_m = 40.0;
  double noise_sd_m = 0.01;  // Gaussian, per beam; 0 for a noiseless scan
};

class Lidar {
 public:
  Lidar(const SegmentIndex& index, const LidarConfig& config) : index_(&index), config_(config) {}

  // Beam i at robot-frame angle (i + 1) * 0.5 deg; ranges clipped to
  // [min, max] after noise (a miss reads max). `rng` may be null only when
  // noise_sd_m is 0.
  void Scan(const Pose& pose, Xoshiro256* rng, std::array<double, kLidarBeams>* ranges) const;
  const LidarConfig& config() const { return config_; }

 private:
  const SegmentIndex* index_;
  LidarConfig config_;
};

// Chunk c = beams 20c .. 20c+19 (robot angles (10c, 10c+10] deg): the median
// of its 20 ranges (the mean of the 10th and 11th smallest, as numpy).
std::array<double, kLidarChunks> ChunkMedians(const std::array<double, kLidarBeams>& ranges);
// The network's 18 scan ranges, left to right: chunks 8, 7, ..., 0, 35, ..., 27.
std::array<double, kScanInputs> FrontChunks(const std::array<double, kLidarChunks>& chunks);
inline constexpr std::array<int, kScanInputs> kFrontChunkOrder = {
    8, 7, 6, 5, 4, 3, 2, 1, 0, 35, 34, 33, 32, 31, 30, 29, 28, 27};

}  // namespace sddpg::sim

#endif  // SDDPG_SIM_LIDAR_H_
