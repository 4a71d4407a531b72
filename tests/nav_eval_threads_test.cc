// nav-eval --threads: episodes run in parallel, one emulator each, and the
// outputs must be byte-identical to --threads 1 (per-episode seeds, results
// in episode order). NAV_EVAL_THREADS_EPISODES episodes of all four training
// environments: a short default, 200 in the slow-labelled variant.
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sddpg::testing::ReferencePath;

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int RunNavEval(const std::string& args, const std::string& log) {
  const std::string cmd = std::string(NAV_EVAL_PATH) + " " + args + " >" + log + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(NavEvalThreadsTest, TwoThreadsGiveTheSerialEpisodesByteForByte) {
  const std::string world = ReferencePath("training_worlds.world");
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  const std::string bias = ReferencePath("sddpg_bw_5_bias.p");
  for (const auto& p : {world, weights, bias}) {
    if (!fs::exists(p)) GTEST_SKIP() << "reference data not found at " << p;
  }
  const std::string dir = sddpg::testing::TestTempDir();
  const auto model = sddpg::formats::ReadSddpgCheckpoint(weights, bias);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const auto compiled = sddpg::compiler::Compile(*model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  const std::string lnet = dir + "/net.lnet";
  ASSERT_TRUE(sddpg::formats::WriteProgramFile(lnet, compiled->program).ok());

  const int per_env = NAV_EVAL_THREADS_EPISODES / 4;
  const std::string episodes = dir + "/episodes.csv";
  ASSERT_EQ(RunNavEval("--world " + world + " --generate all --count " + std::to_string(per_env) +
                           " --seed 5 --episodes " + episodes,
                       dir + "/gen.log"),
            0)
      << Slurp(dir + "/gen.log");
  const std::string common = "--world " + world + " --episodes " + episodes + " --model " + lnet +
                             " --seed 11 --max-steps " +
                             std::to_string(NAV_EVAL_THREADS_MAX_STEPS) + " -q --out ";
  ASSERT_EQ(RunNavEval(common + dir + "/serial --threads 1", dir + "/serial.log"), 0)
      << Slurp(dir + "/serial.log");
  ASSERT_EQ(RunNavEval(common + dir + "/two --threads 2", dir + "/two.log"), 0)
      << Slurp(dir + "/two.log");
  const std::string serial = Slurp(dir + "/serial/episodes.csv");
  // One row per episode plus the header, and more than one outcome: the
  // comparison covers episodes that end differently.
  EXPECT_EQ(static_cast<int>(std::count(serial.begin(), serial.end(), '\n')), 4 * per_env + 1);
  EXPECT_NE(serial.find("success"), std::string::npos) << serial;
  EXPECT_EQ(Slurp(dir + "/two/episodes.csv"), serial);
  EXPECT_EQ(Slurp(dir + "/two/summary.json"), Slurp(dir + "/serial/summary.json"));
  EXPECT_EQ(Slurp(dir + "/two/routes.svg"), Slurp(dir + "/serial/routes.svg"));
}

TEST(NavEvalThreadsTest, RecordStatesAndHtmlNeedOneThread) {
  const std::string world = ReferencePath("training_worlds.world");
  if (!fs::exists(world)) GTEST_SKIP() << "reference data not found at " << world;
  const std::string dir = sddpg::testing::TestTempDir();
  std::ofstream(dir + "/e.csv") << "start_x,start_y,start_yaw,goal_x,goal_y\n8,8,0,9,9\n";
  std::ofstream(dir + "/net.lnet") << "not read";
  EXPECT_NE(
      RunNavEval("--world " + world + " --episodes " + dir + "/e.csv --model " + dir +
                     "/net.lnet --out " + dir + "/o --threads 2 --record-states " + dir + "/s.csv",
                 dir + "/log"),
      0);
  EXPECT_NE(Slurp(dir + "/log").find("--record-states needs --threads 1"), std::string::npos)
      << Slurp(dir + "/log");
  EXPECT_FALSE(fs::exists(dir + "/s.csv"));
  // The HTML page records inferences step by step in the serial order.
  EXPECT_NE(RunNavEval("--world " + world + " --episodes " + dir + "/e.csv --model " + dir +
                           "/net.lnet --out " + dir + "/o --threads 2 --html " + dir + "/r.html",
                       dir + "/log"),
            0);
  EXPECT_NE(Slurp(dir + "/log").find("--html needs --threads 1"), std::string::npos)
      << Slurp(dir + "/log");
  EXPECT_FALSE(fs::exists(dir + "/r.html"));
}

}  // namespace
