// sddpg-train end to end: a short run in a small room writes the actor as
// SDDPG pickles that our reader loads, the learning curve and the state; a
// run stopped halfway and resumed writes the same actor bytes as one that
// was not stopped; bad arguments fail with a message.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "cli_util.h"
#include "sddpg/base/file_util.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg {
namespace {

constexpr char kRoomSdf[] = R"(<?xml version="1.0"?>
<sdf version="1.5"><world name="w">
<model name="walls"><static>1</static><pose>0 0 0 0 0 0</pose>
<link name="l"><collision name="c"><geometry><polyline>
<point>3 3</point><point>13 3</point><point>13 13</point><point>3 13</point>
<height>1</height></polyline></geometry></collision></link></model>
</world></sdf>)";

std::string TinyRun(const std::string& world, const std::string& out) {
  return "--world " + world + " --out " + out +
         " -T 3 --hidden 12,12 --critic-hidden 16 --batch 8 --replay 64 --episodes 3,0,0,0"
         " --step-cap-start 20,1,1,1 --actor-lr 1e-3 --critic-lr 1e-3 --seed 3 -q";
}

TEST(SddpgTrainCliTest, StopAndResumeWritesTheSameActor) {
  const std::string dir = testing::TestTempDir();
  const std::string world = dir + "/room.world";
  ASSERT_OK(WriteFileAtomically(world, std::string(kRoomSdf)));

  const testing::CommandResult whole =
      testing::RunTool(SDDPG_TRAIN_PATH, TinyRun(world, dir + "/whole"), dir);
  ASSERT_EQ(whole.exit_code, 0) << whole.err;
  const testing::CommandResult half = testing::RunTool(
      SDDPG_TRAIN_PATH, TinyRun(world, dir + "/split") + " --stop-after-steps 30", dir);
  ASSERT_EQ(half.exit_code, 0) << half.err;
  const testing::CommandResult rest = testing::RunTool(
      SDDPG_TRAIN_PATH, "--world " + world + " --out " + dir + "/split --resume -q", dir);
  ASSERT_EQ(rest.exit_code, 0) << rest.err;

  for (const char* file : {"actor_weights.p", "actor_bias.p", "critic_weights.p",
                           "learning_curve.csv", "train_state.bin"}) {
    const std::string a = testing::Slurp(dir + "/whole/" + file);
    ASSERT_FALSE(a.empty()) << file;
    EXPECT_EQ(a, testing::Slurp(dir + "/split/" + file)) << file;
  }
  const std::string curve = testing::Slurp(dir + "/whole/learning_curve.csv");
  EXPECT_EQ(curve.substr(0, curve.find('\n')),
            "episode,env,steps,total_steps,reward,outcome,actor_loss,critic_loss,epsilon");
  EXPECT_EQ(std::count(curve.begin(), curve.end(), '\n'), 4);  // header + 3 episodes

  auto model =
      formats::ReadSddpgCheckpoint(dir + "/whole/actor_weights.p", dir + "/whole/actor_bias.p", 3);
  ASSERT_OK(model.status());
  EXPECT_EQ(model.value().ShapeString(), "24-12-12-2");
}

TEST(SddpgTrainCliTest, BadArgumentsFailWithAMessage) {
  const std::string dir = testing::TestTempDir();
  const std::string world = dir + "/room.world";
  ASSERT_OK(WriteFileAtomically(world, std::string(kRoomSdf)));
  testing::CommandResult r = testing::RunTool(
      SDDPG_TRAIN_PATH, "--world " + world + " --out " + dir + "/o --episodes 1,2,3", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--episodes: 4 values (env 1..4) expected, got 3"), std::string::npos)
      << r.err;
  r = testing::RunTool(SDDPG_TRAIN_PATH, "--world " + world + " --out " + dir + "/o --resume", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("train_state.bin"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace sddpg
