#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include <gtest/gtest.h>

#include "sddpg/sim/lidar.h"
#include "sddpg/sim/observation.h"
#include "test_util.h"

namespace sddpg::nav {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

sim::World OneWall() {
  // A vertical wall at x = 2 from y = -10 to 10.
  sim::World w;
  w.segments = {{{2, -10}, {2, 10}}};
  w.min = {2, -10};
  w.max = {2, 10};
  return w;
}

TEST(NavLidar, BeamAnglesAndRanges) {
  const sim::World world = OneWall();
  const sim::SegmentIndex index(world);
  const sim::Lidar lidar(index, {0.15, 40.0, 0.0});
  std::array<double, sim::kLidarBeams> r;
  lidar.Scan({0, 0, 0}, nullptr, &r);
  // Beam 719 is at 360 deg: straight ahead, 2 m to the wall.
  EXPECT_NEAR(r[719], 2.0, 1e-12);
  // Beam 119 at 60 deg CCW: 2 / cos 60 = 4 m.
  EXPECT_NEAR(r[119], 4.0, 1e-9);
  // Beam 659 at 330 deg (30 deg to the right): 2 / cos 30.
  EXPECT_NEAR(r[659], 2.0 / std::cos(30 * kDeg), 1e-9);
  // Beam 179 (90 deg) runs parallel to the wall; beam 359 (180 deg) points
  // away: both read the maximum range.
  EXPECT_EQ(r[179], 40.0);
  EXPECT_EQ(r[359], 40.0);
  // A robot turned 90 deg left sees the wall on its right: beam 539 (270 deg).
  lidar.Scan({0, 0, 90 * kDeg}, nullptr, &r);
  EXPECT_NEAR(r[539], 2.0, 1e-9);
  // Beyond 40 m the wall is out of range; within 0.15 m ranges clip up.
  lidar.Scan({-39, 0, 0}, nullptr, &r);
  EXPECT_EQ(r[719], 40.0);
  lidar.Scan({1.9, 0, 0}, nullptr, &r);
  EXPECT_EQ(r[719], 0.15);
}

TEST(NavLidar, NoiseIsSeededAndSmall) {
  const sim::World world = OneWall();
  const sim::SegmentIndex index(world);
  const sim::Lidar lidar(index, {0.15, 40.0, 0.01});
  std::array<double, sim::kLidarBeams> a, b;
  Xoshiro256 rng_a(3), rng_b(3);
  lidar.Scan({0, 0, 0}, &rng_a, &a);
  lidar.Scan({0, 0, 0}, &rng_b, &b);
  EXPECT_EQ(a, b);
  EXPECT_NE(a[719], 2.0);
  EXPECT_NEAR(a[719], 2.0, 0.06);  // 6 sd
  // The sample sd over the beams that hit the wall is about 0.01.
  double sum2 = 0;
  int n = 0;
  for (int i = 0; i < sim::kLidarBeams; ++i) {
    const double angle = (i + 1) * 0.5 * kDeg;
    if (std::cos(angle) > 0.3) {
      const double err = a[i] - 2.0 / std::cos(angle);
      sum2 += err * err;
      ++n;
    }
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.01, 0.002);
}

TEST(NavLidar, IndexMatchesBruteForceOnTrainingWorld) {
  const std::string path = sddpg::testing::ReferencePath("training_worlds.world");
  SDDPG_REQUIRE_REFERENCE(path);
  const StatusOr<sim::World> world = sim::ReadWorldFile(path);
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  for (const double cell : {2.0, 0.3}) {
    SCOPED_TRACE(cell);
    const sim::SegmentIndex index(*world, cell);
    Xoshiro256 rng(42);
    int hits = 0;
    for (int pose = 0; pose < 200; ++pose) {
      // Poses anywhere, also outside the walls and the grid.
      const sim::Vec2 o{-20 + 40 * rng.NextUniform(), -20 + 40 * rng.NextUniform()};
      const double yaw = 2 * std::numbers::pi * rng.NextUniform();
      for (int i = 0; i < sim::kLidarBeams; ++i) {
        const double a = yaw + (i + 1) * 0.5 * kDeg;
        const sim::Vec2 d{std::cos(a), std::sin(a)};
        const double fast = index.Cast(o, d, 40.0);
        const double slow = index.CastBruteForce(o, d, 40.0);
        ASSERT_EQ(fast, slow) << "pose " << pose << " beam " << i;
        hits += std::isfinite(fast);
      }
      // Along the axes and through grid corners too.
      for (const sim::Vec2 d : {sim::Vec2{1, 0}, sim::Vec2{0, 1}, sim::Vec2{-1, 0},
                                sim::Vec2{0, -1}, sim::Vec2{std::sqrt(0.5), std::sqrt(0.5)}}) {
        const sim::Vec2 corner{std::round(o.x), std::round(o.y)};
        ASSERT_EQ(index.Cast(corner, d, 40.0), index.CastBruteForce(corner, d, 40.0));
      }
    }
    EXPECT_GT(hits, 200 * sim::kLidarBeams / 2);
    // Nearest-obstacle queries agree with a scan of every segment.
    for (int k = 0; k < 2000; ++k) {
      const sim::Vec2 p{-16 + 32 * rng.NextUniform(), -16 + 32 * rng.NextUniform()};
      double brute = std::numeric_limits<double>::infinity();
      for (const sim::Segment& s : world->segments)
        brute = std::min(brute, sim::PointSegmentDistance(p, s));
      const double near = index.NearestWithin(p, 0.5);
      if (brute < 0.5) {
        EXPECT_EQ(near, brute);
      } else {
        EXPECT_TRUE(std::isinf(near));
      }
    }
  }
}

TEST(NavLidar, ChunkMedianAndOrder) {
  std::array<double, sim::kLidarBeams> r;
  // Chunk c holds 20 + c, 21 + c, ... in a scrambled order: the median of
  // k + c for k = 0..19 is c + 9.5 (the mean of the 10th and 11th values).
  for (int c = 0; c < sim::kLidarChunks; ++c) {
    for (int k = 0; k < sim::kBeamsPerChunk; ++k) r[c * sim::kBeamsPerChunk + k] = c + (k * 7) % 20;
  }
  const auto chunks = sim::ChunkMedians(r);
  for (int c = 0; c < sim::kLidarChunks; ++c) EXPECT_EQ(chunks[c], c + 9.5) << c;
  // A near outlier replacing the 15 moves chunk 0's median by one rank only:
  // {0.15, 0..14, 16..19} has 8 and 9 as its 10th and 11th values.
  r[5] = 0.15;
  EXPECT_EQ(sim::ChunkMedians(r)[0], 8.5);
  std::array<double, sim::kLidarChunks> ids;
  std::iota(ids.begin(), ids.end(), 0.0);
  const auto front = sim::FrontChunks(ids);
  const double expected[sim::kScanInputs] = {8,  7,  6,  5,  4,  3,  2,  1,  0,
                                             35, 34, 33, 32, 31, 30, 29, 28, 27};
  for (int k = 0; k < sim::kScanInputs; ++k) EXPECT_EQ(front[k], expected[k]) << k;
}

TEST(NavObservation, GoalBehindLeft) {
  sim::Observation obs;
  obs.pose = {0, 0, 0};
  obs.goal = {-1, 1};  // 135 deg to the left, sqrt(2) m away
  obs.scan_m.fill(40);
  const auto p = sim::ObservationToProbabilities(obs);
  EXPECT_FLOAT_EQ(p[0], 0.75f);
  EXPECT_EQ(p[1], 0.0f);
  EXPECT_FLOAT_EQ(p[2], 0.21213203f);  // 0.3 / sqrt(2)
  // Robot facing +y at (1, 1), goal at the origin: bearing -135 deg, relative
  // -225 deg, which wraps to +135 deg: behind on the left again.
  obs.pose = {1, 1, 90 * kDeg};
  obs.goal = {0, 0};
  const auto q = sim::ObservationToProbabilities(obs);
  EXPECT_FLOAT_EQ(q[0], 0.75f);
  EXPECT_EQ(q[1], 0.0f);
  // Behind on the right: -90 deg -> input 1 = 0.5.
  obs.pose = {0, 0, 0};
  obs.goal = {0, -0.2};
  const auto r = sim::ObservationToProbabilities(obs);
  EXPECT_EQ(r[0], 0.0f);
  EXPECT_FLOAT_EQ(r[1], 0.5f);
  EXPECT_EQ(r[2], 1.0f);  // 0.3 / 0.2 clipped
  obs.goal = {0, 0};
  EXPECT_EQ(sim::ObservationToProbabilities(obs)[2], 1.0f);
}

TEST(NavObservation, SpeedsAndScan) {
  sim::Observation obs;
  obs.pose = {0, 0, 0};
  obs.goal = {3, 0};  // dead ahead: both direction inputs 0, distance 0.1
  obs.linear_mps = 0.25;
  obs.angular_radps = -1.0;
  obs.scan_m.fill(40);
  obs.scan_m[0] = 0.7;   // leftmost (chunk 8)
  obs.scan_m[9] = 0.2;   // chunk 35, just right of ahead
  obs.scan_m[17] = 3.5;  // rightmost (chunk 27)
  auto p = sim::ObservationToProbabilities(obs);
  EXPECT_EQ(p[0], 0.0f);
  EXPECT_EQ(p[1], 0.0f);
  EXPECT_FLOAT_EQ(p[2], 0.1f);
  EXPECT_FLOAT_EQ(p[3], 0.5f);
  EXPECT_EQ(p[4], 0.0f);
  EXPECT_FLOAT_EQ(p[5], 0.5f);
  EXPECT_FLOAT_EQ(p[6], 0.5f);   // 0.35 / 0.7
  EXPECT_EQ(p[15], 1.0f);        // 0.35 / 0.2 clipped
  EXPECT_FLOAT_EQ(p[23], 0.1f);  // 0.35 / 3.5
  EXPECT_FLOAT_EQ(p[7], 0.00875f);
  obs.linear_mps = 0.6;  // faster than 0.5 m/s clips
  obs.angular_radps = 3.0;
  p = sim::ObservationToProbabilities(obs);
  EXPECT_EQ(p[3], 1.0f);
  EXPECT_EQ(p[4], 1.0f);
  EXPECT_EQ(p[5], 0.0f);
  EXPECT_FALSE(std::signbit(p[5]));  // +0, so STATES.csv never shows "-0"
}

// The DDPG actor's 22 values for the same situation as above, by hand:
// g_dir = 0, goal term 0.3 / 3 = 0.1, |v| / 0.5 = 0.5, w / 2 = -0.5 (signed),
// then the 18 scan terms.
TEST(NavObservation, DdpgStateFormByHandAndFromProbabilities) {
  sim::Observation obs;
  obs.pose = {0, 0, 0};
  obs.goal = {3, 0};
  obs.linear_mps = 0.25;
  obs.angular_radps = -1.0;
  obs.scan_m.fill(40);
  obs.scan_m[0] = 0.7;
  obs.scan_m[17] = 3.5;
  auto s = sim::ObservationToDdpgState(obs);
  EXPECT_EQ(s[0], 0.0f);
  EXPECT_FLOAT_EQ(s[1], 0.1f);
  EXPECT_FLOAT_EQ(s[2], 0.5f);
  EXPECT_FLOAT_EQ(s[3], -0.5f);
  EXPECT_FLOAT_EQ(s[4], 0.5f);   // 0.35 / 0.7
  EXPECT_FLOAT_EQ(s[21], 0.1f);  // 0.35 / 3.5
  EXPECT_FLOAT_EQ(s[5], 0.00875f);
  // Goal behind on the right: g_dir = -3 pi / 4 -> -0.75; turning left at 1.5.
  obs.goal = {-1, -1};
  obs.angular_radps = 1.5;
  s = sim::ObservationToDdpgState(obs);
  EXPECT_FLOAT_EQ(s[0], -0.75f);
  EXPECT_FLOAT_EQ(s[3], 0.75f);
  // Derived from the 24 probabilities it is the same, value for value, over a
  // sweep of headings, turn rates and ranges.
  for (int k = 0; k < 200; ++k) {
    obs.pose = {0.1 * k, -0.05 * k, 0.37 * k};
    obs.goal = {3.0 - 0.02 * k, 1.0 + 0.03 * k};
    obs.linear_mps = 0.5 * (k % 11) / 10.0;
    obs.angular_radps = 1.8 * ((k % 13) - 6) / 6.0;
    for (int i = 0; i < sim::kScanInputs; ++i) obs.scan_m[i] = 0.2 + 0.05 * ((k + i) % 40);
    const auto p = sim::ObservationToProbabilities(obs);
    EXPECT_EQ(sim::ProbabilitiesToDdpgState(p), sim::ObservationToDdpgState(obs)) << k;
  }
}

TEST(NavObservation, LidarToInputsEndToEnd) {
  // The wall 0.7 m ahead: chunks 0 and 35 straddle the heading, and their
  // medians are 0.7 / cos of a few degrees, so inputs 14 and 15 are just
  // under 0.5; chunk 8 (80.5..90 deg) sees the wall up to 88.5 deg (beyond,
  // 0.7 / cos > 40 m), so its median is that of the 85 and 85.5 deg beams.
  sim::World world;
  world.segments = {{{0.7, -10}, {0.7, 10}}};
  world.min = {0.7, -10};
  world.max = {0.7, 10};
  const sim::SegmentIndex index(world);
  const sim::Lidar lidar(index, {0.15, 40.0, 0.0});
  std::array<double, sim::kLidarBeams> r;
  lidar.Scan({0, 0, 0}, nullptr, &r);
  sim::Observation obs;
  obs.goal = {5, 0};
  obs.scan_m = sim::FrontChunks(sim::ChunkMedians(r));
  const auto p = sim::ObservationToProbabilities(obs);
  // Chunk 0 covers beams 0..19 (0.5..10 deg); median of 5 and 5.5 deg.
  const double m0 = 0.5 * (0.7 / std::cos(5.0 * kDeg) + 0.7 / std::cos(5.5 * kDeg));
  EXPECT_FLOAT_EQ(p[14], static_cast<float>(0.35 / m0));
  // Chunk 35 covers 350.5..360 deg: median of 355 and 355.5 deg (4.5, 5 right).
  const double m35 = 0.5 * (0.7 / std::cos(5.0 * kDeg) + 0.7 / std::cos(4.5 * kDeg));
  EXPECT_FLOAT_EQ(p[15], static_cast<float>(0.35 / m35));
  const double m8 = 0.5 * (0.7 / std::cos(85.0 * kDeg) + 0.7 / std::cos(85.5 * kDeg));
  EXPECT_FLOAT_EQ(p[6], static_cast<float>(0.35 / m8));
  // Chunk 27 (270.5..280 deg, i.e. 80..89.5 deg to the right) mirrors it:
  // the 10th and 11th smallest ranges are at 84.5 and 85 deg right.
  const double m27 = 0.5 * (0.7 / std::cos(84.5 * kDeg) + 0.7 / std::cos(85.0 * kDeg));
  EXPECT_FLOAT_EQ(p[23], static_cast<float>(0.35 / m27));
}

}  // namespace
}  // namespace sddpg::nav
