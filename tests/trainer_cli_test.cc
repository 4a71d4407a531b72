// sddpg-train end to end: a short run in a small room writes the actor as
// SDDPG pickles that our reader loads, the learning curve and the state; a
// run stopped halfway and resumed writes the same actor bytes as one that
// was not stopped; bad arguments fail with a message.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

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

// --checkpoint-every 2 over 5 episodes: checkpoints after episodes 2 and 4
// and at the end, each also kept as snapshots/epN_{weights,bias}.p, readable
// SDDPG pickles; the last snapshot is the final actor, byte for byte, and
// the actor changes between snapshots (it trains).
TEST(SddpgTrainCliTest, CheckpointEveryWritesNumberedSnapshots) {
  const std::string dir = testing::TestTempDir();
  const std::string world = dir + "/room.world";
  ASSERT_OK(WriteFileAtomically(world, std::string(kRoomSdf)));
  std::string args = TinyRun(world, dir + "/run") + " --checkpoint-every 2";
  args.replace(args.find("--episodes 3,0,0,0"), 18, "--episodes 5,0,0,0");
  const testing::CommandResult r = testing::RunTool(SDDPG_TRAIN_PATH, args, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> snapshots;
  for (const auto& entry : std::filesystem::directory_iterator(dir + "/run/snapshots")) {
    snapshots.push_back(entry.path().filename().string());
  }
  std::sort(snapshots.begin(), snapshots.end());
  EXPECT_EQ(snapshots, (std::vector<std::string>{"ep2_bias.p", "ep2_weights.p", "ep4_bias.p",
                                                 "ep4_weights.p", "ep5_bias.p", "ep5_weights.p"}));
  for (const char* ep : {"ep2", "ep4", "ep5"}) {
    const std::string base = dir + "/run/snapshots/" + ep;
    auto model = formats::ReadSddpgCheckpoint(base + "_weights.p", base + "_bias.p", 3);
    ASSERT_OK(model.status());
    EXPECT_EQ(model.value().ShapeString(), "24-12-12-2") << ep;
  }
  EXPECT_EQ(testing::Slurp(dir + "/run/snapshots/ep5_weights.p"),
            testing::Slurp(dir + "/run/actor_weights.p"));
  EXPECT_EQ(testing::Slurp(dir + "/run/snapshots/ep5_bias.p"),
            testing::Slurp(dir + "/run/actor_bias.p"));
  EXPECT_NE(testing::Slurp(dir + "/run/snapshots/ep2_weights.p"),
            testing::Slurp(dir + "/run/snapshots/ep4_weights.p"));
  const std::string curve = testing::Slurp(dir + "/run/learning_curve.csv");
  EXPECT_EQ(std::count(curve.begin(), curve.end(), '\n'), 6);  // header + 5 episodes
}

// SIGINT during training: the run saves a checkpoint, says where, exits 0,
// and that state is exact: resuming it to step N gives the same actor bytes
// as an uninterrupted run stopped at step N.
TEST(SddpgTrainCliTest, SigintSavesAStateThatResumesExactly) {
  const std::string dir = testing::TestTempDir();
  const std::string world = dir + "/room.world";
  ASSERT_OK(WriteFileAtomically(world, std::string(kRoomSdf)));
  // Long enough (2000 episodes of up to 20 steps) never to finish before
  // the signal; without -q it reports every episode, which is after the
  // signal handlers are installed.
  std::vector<std::string> args = {SDDPG_TRAIN_PATH,
                                   "--world",
                                   world,
                                   "--out",
                                   dir + "/run",
                                   "-T",
                                   "3",
                                   "--hidden",
                                   "12,12",
                                   "--critic-hidden",
                                   "16",
                                   "--batch",
                                   "8",
                                   "--replay",
                                   "64",
                                   "--episodes",
                                   "2000,0,0,0",
                                   "--step-cap-start",
                                   "20,1,1,1",
                                   "--seed",
                                   "3",
                                   "--checkpoint-every",
                                   "100000"};
  const std::string err_path = dir + "/train.err";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(err, 2);
    dup2(devnull, 1);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  // Wait (at most 60 s) for the second episode report.
  bool started = false;
  for (int i = 0; i < 600 && !started; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    started = testing::Slurp(err_path).find("ep 2/") != std::string::npos;
  }
  ASSERT_EQ(kill(pid, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(started) << testing::Slurp(err_path);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << testing::Slurp(err_path);
  const std::string err = testing::Slurp(err_path);
  const std::size_t at = err.find("sddpg-train: interrupted at step ");
  ASSERT_NE(at, std::string::npos) << err;
  EXPECT_NE(err.find("continue with --resume", at), std::string::npos) << err;
  std::istringstream number(err.substr(at + 33));
  long long step = 0;
  number >> step;
  ASSERT_GT(step, 0) << err;
  for (const char* file : {"actor_weights.p", "actor_bias.p", "train_state.bin"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/run/" + file)) << file;
  }

  const std::string stop_at = std::to_string(step + 25);
  const auto resumed = testing::RunTool(
      SDDPG_TRAIN_PATH,
      "--world " + world + " --out " + dir + "/run --resume -q --stop-after-steps " + stop_at, dir);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  std::string straight;
  for (std::size_t i = 1; i < args.size(); ++i) {
    straight += (args[i] == dir + "/run" ? dir + "/straight" : args[i]) + " ";
  }
  const auto uninterrupted =
      testing::RunTool(SDDPG_TRAIN_PATH, straight + "-q --stop-after-steps " + stop_at, dir);
  ASSERT_EQ(uninterrupted.exit_code, 0) << uninterrupted.err;
  for (const char* file : {"actor_weights.p", "actor_bias.p", "train_state.bin"}) {
    EXPECT_EQ(testing::Slurp(dir + "/run/" + file), testing::Slurp(dir + "/straight/" + file))
        << file;
  }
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
