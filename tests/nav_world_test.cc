#include <cmath>
#include <numbers>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "sddpg/sim/world.h"
#include "test_util.h"

namespace sddpg::nav {
namespace {

const std::string kWorld = sddpg::testing::ReferencePath("training_worlds.world");

void ExpectPoint(sim::Vec2 p, double x, double y) {
  EXPECT_NEAR(p.x, x, 1e-12);
  EXPECT_NEAR(p.y, y, 1e-12);
}

TEST(NavWorld, TrainingWorldLoads) {
  SDDPG_REQUIRE_REFERENCE(kWorld);
  const StatusOr<sim::World> world = sim::ReadWorldFile(kWorld);
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  // 31 models in the file; `target` is not static, so not an obstacle. Each
  // of the other 30 is one closed 4-point polyline: 4 segments.
  EXPECT_EQ(world->models.size(), 30u);
  EXPECT_EQ(world->segments.size(), 120u);
  for (const sim::WorldModel& m : world->models) {
    EXPECT_NE(m.name, "target");
    EXPECT_EQ(m.num_segments, 4) << m.name;
  }
  // env1wall1 in the file: points (-2 -2) (-1 -2) (-1 -15) (-2 -15), closed.
  const sim::WorldModel& wall = world->models.front();
  EXPECT_EQ(wall.name, "env1wall1");
  const sim::Segment* s = &world->segments[wall.first_segment];
  ExpectPoint(s[0].a, -2, -2);
  ExpectPoint(s[0].b, -1, -2);
  ExpectPoint(s[1].b, -1, -15);
  ExpectPoint(s[2].b, -2, -15);
  ExpectPoint(s[3].a, -2, -15);
  ExpectPoint(s[3].b, -2, -2);
  // env4obs6, the last model: (-8 4) (-8 4.5) (-12 4.5) (-12 4).
  const sim::WorldModel& last = world->models.back();
  EXPECT_EQ(last.name, "env4obs6");
  ExpectPoint(world->segments[last.first_segment + 2].a, -12, 4.5);
  ExpectPoint(world->segments[last.first_segment + 2].b, -12, 4);
  // The outer walls span -15..15 in x and y.
  ExpectPoint(world->min, -15, -15);
  ExpectPoint(world->max, 15, 15);
}

std::string Sdf(const std::string& body, const std::string& version = "1.5") {
  return "<?xml version=\"1.0\"?>\n<sdf version=\"" + version + "\">\n<world name=\"w\">\n" + body +
         "</world>\n</sdf>\n";
}

TEST(NavWorld, PosedYawedBox) {
  // Model at (1, 2) turned 90 deg; link 0.5 m along the model's x (world +y)
  // -> link frame at (1, 2.5), yaw 90; collision 0.5 along the link's y
  // (world -x) and turned another 90 -> frame (0.5, 2.5), yaw 180. The 2 x 1
  // box's corner (+1, +0.5) maps to (0.5 - 1, 2.5 - 0.5) = (-0.5, 2), and
  // the box covers x -0.5..1.5, y 2..3.
  const std::string xml = Sdf(R"(
    <model name="box">
      <static>true</static>
      <pose>1 2 0 0 0 1.5707963267948966</pose>
      <link name="l">
        <pose>0.5 0 0 0 0 0</pose>
        <collision name="c">
          <pose>0 0.5 0 0 0 1.5707963267948966</pose>
          <geometry><box><size>2 1 0.5</size></box></geometry>
        </collision>
      </link>
    </model>
    <model name="moving">
      <link name="l"><collision name="c"><geometry><box><size>1 1 1</size></box></geometry></collision></link>
    </model>)");
  const StatusOr<sim::World> world = sim::ParseWorldSdf(xml, "tiny.world");
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  ASSERT_EQ(world->segments.size(), 4u);
  ASSERT_EQ(world->models.size(), 1u);
  const auto& s = world->segments;
  // Corners in order (+hx,+hy), (-hx,+hy), (-hx,-hy), (+hx,-hy) of the box frame.
  EXPECT_NEAR(s[0].a.x, -0.5, 1e-12);
  EXPECT_NEAR(s[0].a.y, 2.0, 1e-12);
  EXPECT_NEAR(s[1].a.x, 1.5, 1e-12);
  EXPECT_NEAR(s[1].a.y, 2.0, 1e-12);
  EXPECT_NEAR(s[2].a.x, 1.5, 1e-12);
  EXPECT_NEAR(s[2].a.y, 3.0, 1e-12);
  EXPECT_NEAR(s[3].a.x, -0.5, 1e-12);
  EXPECT_NEAR(s[3].a.y, 3.0, 1e-12);
  EXPECT_NEAR(s[3].b.x, -0.5, 1e-12);
  EXPECT_NEAR(s[3].b.y, 2.0, 1e-12);
}

TEST(NavWorld, CylinderIsCircumscribedPolygon) {
  const std::string xml = Sdf(R"(
    <model name="post"><static>1</static><pose>3 -1 0 0 0 0.3</pose>
      <link name="l"><collision name="c"><geometry>
        <cylinder><radius>0.5</radius><length>1</length></cylinder>
      </geometry></collision></link></model>)",
                              "1.6");
  const StatusOr<sim::World> world = sim::ParseWorldSdf(xml, "cyl.world");
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  ASSERT_EQ(world->segments.size(), static_cast<std::size_t>(sim::kCirclePolygonSides));
  const double circumradius = 0.5 / std::cos(std::numbers::pi / sim::kCirclePolygonSides);
  for (const sim::Segment& s : world->segments) {
    EXPECT_NEAR(std::hypot(s.a.x - 3, s.a.y + 1), circumradius, 1e-12);
    // Each edge touches the true circle at its midpoint.
    EXPECT_NEAR(sim::PointSegmentDistance({3, -1}, s), 0.5, 1e-12);
  }
}

TEST(NavWorld, PolylineInCollisionFrame) {
  // A 2-point polyline is one segment; the collision pose shifts it.
  const std::string xml = Sdf(R"(
    <model name="m"><static>true</static><link name="l"><collision name="c">
      <pose>10 0 0 0 0 0</pose>
      <geometry><polyline><point>0 0</point><point>0 1</point><height>1</height></polyline></geometry>
    </collision></link></model>)",
                              "1.4");
  const StatusOr<sim::World> world = sim::ParseWorldSdf(xml, "p.world");
  ASSERT_TRUE(world.ok()) << world.status().ToString();
  ASSERT_EQ(world->segments.size(), 1u);
  EXPECT_EQ(world->segments[0].a.x, 10);
  EXPECT_EQ(world->segments[0].b.y, 1);
}

void ExpectError(const std::string& xml, StatusCode code, const std::string& substring) {
  const StatusOr<sim::World> world = sim::ParseWorldSdf(xml, "bad.world");
  ASSERT_FALSE(world.ok()) << "expected an error containing " << substring;
  EXPECT_EQ(world.status().code(), code) << world.status().ToString();
  EXPECT_NE(world.status().message().find(substring), std::string::npos)
      << world.status().message();
}

TEST(NavWorld, Errors) {
  ExpectError("<sdf version=\"1.5\"><world>", StatusCode::kInvalidArgument,
              "bad.world:1: malformed XML");
  ExpectError("", StatusCode::kInvalidArgument, "malformed XML");
  ExpectError("<world/>", StatusCode::kInvalidArgument, "no <sdf> root");
  ExpectError(Sdf("", "1.7"), StatusCode::kUnimplemented, "SDF version \"1.7\"");
  const std::string bad_point =
      Sdf("<model name=\"m\"><static>true</static><link name=\"l\"><collision name=\"c\">\n"
          "<geometry><polyline>\n<point>1 x</point><point>0 0</point></polyline></geometry>"
          "</collision></link></model>\n");
  ExpectError(bad_point, StatusCode::kInvalidArgument, "bad.world:6: <point>: expected a finite");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><link name=\"l\"><collision name=\"c\">"
                  "<geometry><polyline><point>1 2 3</point><point>0 0</point></polyline>"
                  "</geometry></collision></link></model>"),
              StatusCode::kInvalidArgument, "expected 2 numbers, found more");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><link name=\"l\"><collision name=\"c\">"
                  "<geometry><box/></geometry></collision></link></model>"),
              StatusCode::kInvalidArgument, "<box>: missing <size>");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><link name=\"l\"><collision name=\"c\">"
                  "<geometry><mesh><uri>x.dae</uri></mesh></geometry></collision></link></model>"),
              StatusCode::kUnimplemented, "model \"m\": collision geometry <mesh>");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><pose>0 0 0 0.5 0 0</pose></model>"),
              StatusCode::kUnimplemented, "roll or pitch");
  ExpectError(Sdf("<model name=\"m\"><static>maybe</static></model>"), StatusCode::kInvalidArgument,
              "<static>: model \"m\": expected true/false");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><pose>0 0 nan 0 0 0</pose></model>"),
              StatusCode::kInvalidArgument, "<pose>: expected a finite number");
  ExpectError(Sdf("<model name=\"m\"><static>true</static><link name=\"l\"><collision name=\"c\">"
                  "</collision></link></model>"),
              StatusCode::kInvalidArgument, "without <geometry>");
}

TEST(NavWorld, MissingFileIsNotFound) {
  const StatusOr<sim::World> world = sim::ReadWorldFile("/nonexistent/x.world");
  ASSERT_FALSE(world.ok());
  EXPECT_EQ(world.status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace sddpg::nav
