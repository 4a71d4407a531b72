#include <cmath>
#include <numbers>
#include <set>

#include <gtest/gtest.h>

#include "sddpg/nav/evaluation.h"
#include "sddpg/sim/episodes.h"
#include "sddpg/sim/robot.h"
#include "test_util.h"

namespace sddpg::nav {
namespace {

TEST(NavRobot, StraightAndArc) {
  sim::DiffDriveRobot robot;
  robot.Reset({1, 2, 0});
  EXPECT_DOUBLE_EQ(robot.Step(0.5, 0.5), 0.05);
  EXPECT_DOUBLE_EQ(robot.pose().x, 1.05);
  EXPECT_DOUBLE_EQ(robot.pose().y, 2.0);
  // left 0.05, right 0.5: v = 0.275 m/s, w = 0.45 / 0.25 = 1.8 rad/s. Over
  // 0.1 s the arc of radius v / w turns 0.18 rad:
  // dx = (v/w) sin 0.18 = 0.0273517..., dy = (v/w)(1 - cos 0.18) = 0.0024683...
  robot.Reset({0, 0, 0});
  robot.Step(0.05, 0.5);
  EXPECT_DOUBLE_EQ(robot.linear_mps(), 0.275);
  EXPECT_DOUBLE_EQ(robot.angular_radps(), 1.8);
  EXPECT_NEAR(robot.pose().x, 0.027351740384500924, 1e-15);
  EXPECT_NEAR(robot.pose().y, 0.00246832471292589, 1e-15);
  EXPECT_NEAR(robot.pose().yaw, 0.18, 1e-15);
  // A full circle in 20 steps comes back to the start (exact arcs, no drift).
  robot.Reset({3, 4, 0.5});
  const double w = 2 * std::numbers::pi / 2.0;  // one turn in 2 s
  const double v = 0.3;
  const double left = v - w * 0.25 / 2, right = v + w * 0.25 / 2;
  for (int k = 0; k < 20; ++k) robot.Step(left, right);
  EXPECT_NEAR(robot.pose().x, 3, 1e-12);
  EXPECT_NEAR(robot.pose().y, 4, 1e-12);
  EXPECT_NEAR(std::remainder(robot.pose().yaw - 0.5, 2 * std::numbers::pi), 0, 1e-12);
}

TEST(NavRobot, VelocityLag) {
  sim::RobotConfig config;
  config.velocity_lag_s = 0.1;  // one step: alpha = 1 - e^-1
  sim::DiffDriveRobot robot(config);
  robot.Reset({0, 0, 0});
  robot.Step(0.4, 0.4);
  EXPECT_NEAR(robot.linear_mps(), 0.4 * 0.6321205588285577, 1e-15);
  EXPECT_NEAR(robot.pose().x, 0.04 * 0.6321205588285577, 1e-15);
  robot.Step(0.4, 0.4);
  EXPECT_NEAR(robot.linear_mps(), 0.4 * (1 - std::exp(-2.0)), 1e-15);
}

// Fixed wheel speeds, whatever the robot sees.
class ScriptedBackend final : public ActorBackend {
 public:
  ScriptedBackend(double left, double right) : left_(left), right_(right) {}
  BackendKind kind() const override { return BackendKind::kFloat; }
  bool models_energy() const override { return true; }
  Status Reseed(std::uint64_t) override { return OkStatus(); }
  Status Act(std::span<const float> p, x86_host::WheelCommand* c, double* e) override {
    if (p.size() != 24) return InternalError("wrong input count");
    c->left_mps = left_;
    c->right_mps = right_;
    *e = 2.5;
    return OkStatus();
  }

 private:
  double left_, right_;
};

SanNavController Scripted(double left, double right) {
  SanNavController c;
  EXPECT_TRUE(c.configure(std::make_unique<ScriptedBackend>(left, right)).ok());
  return c;
}

sim::World WallAt(double x) {
  sim::World w;
  w.segments = {{{x, -5}, {x, 5}}};
  w.min = {x, -5};
  w.max = {x, 5};
  return w;
}

TEST(NavEpisode, CollisionSuccessTimeout) {
  const sim::Simulator sim(WallAt(1.0), sim::SimConfig{});
  // 0.05 m a step towards the wall at x = 1: the centre is within 0.18 m once
  // x > 0.82, i.e. after step 17 (x = 0.85).
  SanNavController fwd = Scripted(0.5, 0.5);
  StatusOr<sim::EpisodeResult> r = sim.RunEpisode({{0, 0, 0}, {5, 5}}, fwd, 1, nullptr);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->outcome, sim::Outcome::kCollision);
  EXPECT_EQ(r->steps, 17);
  EXPECT_NEAR(r->path_m, 0.85, 1e-12);
  EXPECT_EQ(r->time_s, 1.7);
  EXPECT_DOUBLE_EQ(r->energy_uj, 17 * 2.5);
  EXPECT_EQ(r->route.size(), 18u);
  // Goal 0.62 m ahead: distance 0.52 after 2 steps, 0.47 (< 0.5) after 3.
  std::vector<float> states;
  r = sim.RunEpisode({{0, 0, 0}, {0.62, 0}}, fwd, 1, &states);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->outcome, sim::Outcome::kSuccess);
  EXPECT_EQ(r->steps, 3);
  ASSERT_EQ(states.size(), 3u * 24);
  EXPECT_FLOAT_EQ(states[2], static_cast<float>(0.3 / 0.62));  // first step's goal term
  EXPECT_EQ(states[3], 0.0f);                                  // not moving yet
  EXPECT_FLOAT_EQ(states[24 + 3], 1.0f);                       // then 0.5 m/s
  // Turning on the spot never arrives.
  sim::SimConfig short_run;
  short_run.max_steps = 25;
  const sim::Simulator sim2(WallAt(1.0), short_run);
  SanNavController spin = Scripted(-0.1, 0.1);
  r = sim2.RunEpisode({{0, 0, 0}, {-3, 0}}, spin, 1, nullptr);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->outcome, sim::Outcome::kTimeout);
  EXPECT_EQ(r->steps, 25);
  EXPECT_EQ(r->path_m, 0);
  // A start inside the collision distance ends before any step.
  r = sim.RunEpisode({{0.9, 0, 0}, {-3, 0}}, fwd, 1, nullptr);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->outcome, sim::Outcome::kCollision);
  EXPECT_EQ(r->steps, 0);
}

TEST(NavEpisode, UnconfiguredControllerFails) {
  const sim::Simulator sim(WallAt(1.0), sim::SimConfig{});
  SanNavController none;
  const StatusOr<sim::EpisodeResult> r = sim.RunEpisode({{0, 0, 0}, {5, 5}}, none, 1, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("not configured"), std::string::npos);
}

TEST(NavEpisodes, GenerationFollowsTheEnvironmentRules) {
  const std::string path = sddpg::testing::ReferencePath("training_worlds.world");
  SDDPG_REQUIRE_REFERENCE(path);
  const StatusOr<sim::World> world = sim::ReadWorldFile(path);
  ASSERT_TRUE(world.ok());
  const sim::SegmentIndex index(*world);
  auto clearance = [&](sim::Vec2 p) {
    double d = 1e9;
    for (const sim::Segment& s : world->segments) d = std::min(d, sim::PointSegmentDistance(p, s));
    return d;
  };
  // Sampling boxes and separations of SDDPG.md 4, written out again here.
  struct Rule {
    double x0, x1, y0, y1, sep;
  };
  const Rule rules[4] = {
      {4, 12, 4, 12, 1}, {5.75, 10.25, -11, -5, 3}, {-9.75, -6.25, -9, -7, 1}, {-14, -2, 2, 14, 5}};
  for (int env = 1; env <= 4; ++env) {
    const StatusOr<sim::TrainingEnv> spec = sim::GetTrainingEnv(env);
    ASSERT_TRUE(spec.ok());
    const StatusOr<std::vector<sim::EpisodeSpec>> eps = sim::GenerateEpisodes(index, *spec, 50, 9);
    ASSERT_TRUE(eps.ok()) << eps.status().ToString();
    ASSERT_EQ(eps->size(), 50u);
    const Rule& rule = rules[env - 1];
    for (const sim::EpisodeSpec& e : *eps) {
      if (env == 1) {
        EXPECT_EQ(e.start.x, 8);
        EXPECT_EQ(e.start.y, 8);
      } else {
        EXPECT_TRUE(e.start.x >= rule.x0 && e.start.x <= rule.x1 && e.start.y >= rule.y0 &&
                    e.start.y <= rule.y1);
      }
      EXPECT_TRUE(e.goal.x >= rule.x0 && e.goal.x <= rule.x1 && e.goal.y >= rule.y0 &&
                  e.goal.y <= rule.y1);
      EXPECT_GE(std::hypot(e.goal.x - e.start.x, e.goal.y - e.start.y), rule.sep);
      EXPECT_GE(clearance(e.goal), 0.5);
      EXPECT_GE(clearance({e.start.x, e.start.y}), 0.5);
      EXPECT_TRUE(e.start.yaw >= -std::numbers::pi && e.start.yaw < std::numbers::pi);
    }
    // Deterministic in the seed.
    const StatusOr<std::vector<sim::EpisodeSpec>> again =
        sim::GenerateEpisodes(index, *spec, 50, 9);
    const StatusOr<std::vector<sim::EpisodeSpec>> other =
        sim::GenerateEpisodes(index, *spec, 50, 10);
    EXPECT_EQ(sim::FormatEpisodesCsv(*eps), sim::FormatEpisodesCsv(*again));
    EXPECT_NE(sim::FormatEpisodesCsv(*eps), sim::FormatEpisodesCsv(*other));
  }
  EXPECT_EQ(sim::GetTrainingEnv(5).status().code(), StatusCode::kInvalidArgument);
}

TEST(NavEpisodes, CsvRoundTripAndErrors) {
  const std::string text =
      "start_x,start_y,start_yaw,goal_x,goal_y\n8,8,0.5,10.25,-3\r\n-1.5,2,0,3,4\n";
  const StatusOr<std::vector<sim::EpisodeSpec>> eps = sim::ParseEpisodesCsv(text, "e.csv");
  ASSERT_TRUE(eps.ok()) << eps.status().ToString();
  ASSERT_EQ(eps->size(), 2u);
  EXPECT_EQ((*eps)[0].start.yaw, 0.5);
  EXPECT_EQ((*eps)[0].goal.x, 10.25);
  EXPECT_EQ((*eps)[1].start.x, -1.5);
  EXPECT_EQ(sim::FormatEpisodesCsv(*eps),
            "start_x,start_y,start_yaw,goal_x,goal_y\n8,8,0.5,10.25,-3\n-1.5,2,0,3,4\n");
  auto expect_error = [](const std::string& t, StatusCode code, const std::string& sub) {
    const StatusOr<std::vector<sim::EpisodeSpec>> r = sim::ParseEpisodesCsv(t, "e.csv");
    ASSERT_FALSE(r.ok()) << sub;
    EXPECT_EQ(r.status().code(), code);
    EXPECT_NE(r.status().message().find(sub), std::string::npos) << r.status().message();
  };
  expect_error("", StatusCode::kOutOfRange, "empty file");
  expect_error("x,y\n", StatusCode::kInvalidArgument, "e.csv:1: expected the header");
  expect_error("start_x,start_y,start_yaw,goal_x,goal_y\n1,2,3,4\n", StatusCode::kInvalidArgument,
               "e.csv:2:4: expected 5 fields");
  expect_error("start_x,start_y,start_yaw,goal_x,goal_y\n1,2,3,4,5,6\n",
               StatusCode::kInvalidArgument, "e.csv:2:6: expected 5 fields, found more");
  expect_error("start_x,start_y,start_yaw,goal_x,goal_y\n1,2,x,4,5\n", StatusCode::kInvalidArgument,
               "e.csv:2:3: expected a finite number, found \"x\"");
  expect_error("start_x,start_y,start_yaw,goal_x,goal_y\n1,2,inf,4,5\n",
               StatusCode::kInvalidArgument, "e.csv:2:3: expected a finite number");
  expect_error("start_x,start_y,start_yaw,goal_x,goal_y\n1,2,3,4,5\n\n1,2,3,4,5\n",
               StatusCode::kInvalidArgument, "e.csv:4: row after a blank line");
}

}  // namespace
}  // namespace sddpg::nav
