// sddpgc as a user runs it: exit codes, stdout and stderr.
#include <filesystem>

#include <gtest/gtest.h>

#include "cli_util.h"
#include "sddpg/base/file_util.h"

namespace sddpg {
namespace {

using testing::ReferencePath;
using testing::RunTool;

const std::string kSddpgc = SDDPGC_PATH;

TEST(SddpgcInspectTest, ReferencePairShowsTheArchitecture) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const auto r =
      RunTool(kSddpgc, "inspect " + weights + " " + ReferencePath("sddpg_bw_5_bias.p"), dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("24-256-256-256-2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("T = 5"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("256 x 24"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 x 256"), std::string::npos) << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST(SddpgcInspectTest, JsonForTheReferencePair) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const auto r = RunTool(
      kSddpgc, "inspect --json " + weights + " " + ReferencePath("sddpg_bw_5_bias.p"), dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"shape\": \"24-256-256-256-2\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"timesteps\": 5"), std::string::npos) << r.out;
}

TEST(SddpgcInspectTest, TorchLegacyDdpg) {
  const std::string path = ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  const std::string dir = testing::TestTempDir();
  const auto r = RunTool(kSddpgc, "inspect " + path, dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("22-256-256-256-2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sigmoid"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("torch-legacy"), std::string::npos) << r.out;
}

TEST(SddpgcInspectTest, GarbageFileGivesOneClearError) {
  const std::string dir = testing::TestTempDir();
  const std::string path = dir + "/garbage.bin";
  ASSERT_TRUE(WriteFileAtomically(path, std::string("this is not a checkpoint")).ok());
  const auto r = RunTool(kSddpgc, "inspect " + path, dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("garbage.bin"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unrecognised file format"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(SddpgcInspectTest, MaliciousPickleIsRefusedAndNotRun) {
  const std::string dir = testing::TestTempDir();
  const std::string marker = dir + "/pwned";
  // protocol 2: GLOBAL os.system, 'touch <marker>', TUPLE1, REDUCE, STOP.
  std::string pickle = "\x80\x02" "cos\nsystem\n";
  const std::string command = "touch " + marker;
  pickle += 'X';
  for (int i = 0; i < 4; ++i) pickle += static_cast<char>((command.size() >> (8 * i)) & 0xff);
  pickle += command + "\x85R.";
  ASSERT_TRUE(WriteFileAtomically(dir + "/evil_weights.p", pickle).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/evil_bias.p", pickle).ok());
  const auto r =
      RunTool(kSddpgc, "inspect " + dir + "/evil_weights.p " + dir + "/evil_bias.p", dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("refusing to load: pickle calls os.system"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("evil_weights.p"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(marker));
}

TEST(SddpgcInspectTest, MissingFileAndHelp) {
  const std::string dir = testing::TestTempDir();
  const auto missing = RunTool(kSddpgc, "inspect " + dir + "/nope.p", dir);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find("nope.p"), std::string::npos) << missing.err;
  const auto help = RunTool(kSddpgc, "inspect --help", dir);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("--json"), std::string::npos);
}

}  // namespace
}  // namespace sddpg
