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
  const auto r =
      RunTool(kSddpgc, "inspect --json " + weights + " " + ReferencePath("sddpg_bw_5_bias.p"), dir);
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
  std::string pickle =
      "\x80\x02"
      "cos\nsystem\n";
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

namespace sddpg {
namespace {

TEST(SddpgcCompileTest, CompilesTheReferenceAndWritesTheReport) {
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const auto r = testing::RunTool(
      kSddpgc,
      "compile " + weights + " " + testing::ReferencePath("sddpg_bw_5_bias.p") + " -o " + dir +
          "/net.lnet --placement reference --report " + dir + "/report.json",
      dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("9 cores on 1 chip(s)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("synapse bits"), std::string::npos) << r.out;
  const std::string report = testing::Slurp(dir + "/report.json");
  EXPECT_NE(report.find("\"placement\": \"reference\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"vth_mant\": 233"), std::string::npos) << report;
  const auto inspect = testing::RunTool(kSddpgc, "inspect " + dir + "/net.lnet", dir);
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_NE(inspect.out.find("output spikes counted at steps 6..10"), std::string::npos)
      << inspect.out;
  EXPECT_NE(inspect.out.find("bias spikes for layer 3 at steps 4..8"), std::string::npos);
  const auto json = testing::RunTool(kSddpgc, "inspect --json " + dir + "/net.lnet", dir);
  ASSERT_EQ(json.exit_code, 0) << json.err;
  EXPECT_NE(json.out.find("\"epoch_length\": 10"), std::string::npos) << json.out;
}

TEST(SddpgcCompileTest, FailureLeavesNoOutputBehind) {
  const std::string dir = testing::TestTempDir();
  const std::string garbage = dir + "/bad_weights.p";
  ASSERT_TRUE(WriteFileAtomically(garbage, std::string("\x80\x03]q\x00.", 6)).ok());
  const auto r = testing::RunTool(
      kSddpgc,
      "compile " + garbage + " " + garbage + " -o " + dir + "/net.lnet --report " + dir + "/r.json",
      dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("bad_weights.p"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/net.lnet"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/r.json"));
}

TEST(SddpgcCompileTest, BadOptionIsRefused) {
  const std::string dir = testing::TestTempDir();
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const auto r =
      testing::RunTool(kSddpgc,
                       "compile " + weights + " " + testing::ReferencePath("sddpg_bw_5_bias.p") +
                           " -o " + dir + "/net.lnet --placement sideways",
                       dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("sideways"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/net.lnet"));
}

}  // namespace
}  // namespace sddpg
