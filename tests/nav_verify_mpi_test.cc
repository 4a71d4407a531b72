// nav-eval and sddpgc verify under `mpirun -np 2`, as a user runs them: the
// ranks share the episodes / inferences, rank 0 alone writes, and the
// outputs (episodes.csv, summary.json, routes.svg, heatmap.svg; verify's
// printed report, its JSON and its exit code) are byte-identical to the
// single-process run. An error says itself once and leaves no output, and a
// killed rank ends the run with a clear error and no output file. Labels
// slow and mpi (CI step `mpi`); built only with MPI (SDDPG_HAVE_MPI).
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "cli_util.h"

namespace sddpg {
namespace {

namespace fs = std::filesystem;
using testing::ReferencePath;
using testing::RunTool;
using testing::Slurp;

const std::string kNavEval = NAV_EVAL_PATH;
const std::string kSddpgc = SDDPGC_PATH;

// --oversubscribe: 2 ranks on a machine that may have fewer free slots;
// --allow-run-as-root: CI containers run as root.
std::string Mpirun(int ranks, const std::string& tool) {
  return std::string(MPIRUN_PATH) + " --oversubscribe --allow-run-as-root -np " +
         std::to_string(ranks) + " " + tool;
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++n;
  }
  return n;
}

// The SDDPG actor compiled (default options), and a small episode file of
// all four training environments.
struct NavFixture {
  std::string dir, world, lnet, episodes;
};

NavFixture MakeNav(int per_env) {
  NavFixture f;
  f.dir = testing::TestTempDir();
  f.world = ReferencePath("training_worlds.world");
  f.lnet = f.dir + "/net.lnet";
  f.episodes = f.dir + "/episodes.csv";
  const auto compiled = RunTool(kSddpgc,
                                "compile " + ReferencePath("sddpg_bw_5_weights.p") + " " +
                                    ReferencePath("sddpg_bw_5_bias.p") + " -q -o " + f.lnet,
                                f.dir);
  EXPECT_EQ(compiled.exit_code, 0) << compiled.err;
  const auto generated = RunTool(kNavEval,
                                 "--world " + f.world + " --generate all --count " +
                                     std::to_string(per_env) + " --seed 5 --episodes " + f.episodes,
                                 f.dir);
  EXPECT_EQ(generated.exit_code, 0) << generated.err;
  return f;
}

std::string NavArgs(const NavFixture& f, const std::string& out, int max_steps) {
  return "--world " + f.world + " --episodes " + f.episodes + " --model " + f.lnet +
         " --seed 11 --max-steps " + std::to_string(max_steps) + " -q --out " + out;
}

std::string NavOutputs(const std::string& out) {
  std::string all;
  for (const char* file : {"episodes.csv", "summary.json", "routes.svg", "heatmap.svg"}) {
    all += std::string("--- ") + file + "\n" + Slurp(out + "/" + file);
  }
  return all;
}

TEST(NavEvalMpiTest, TwoRanksGiveTheSerialOutputsByteForByte) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("training_worlds.world"));
  SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
  // 10 episodes: an odd share per rank (5 each, interleaved) and more than
  // one outcome.
  const NavFixture f = [] {
    NavFixture made = MakeNav(3);
    // Keep 10 of the 12 (header + rows).
    std::ifstream in(made.episodes);
    std::string line, kept;
    for (int n = 0; n < 11 && std::getline(in, line); ++n) kept += line + "\n";
    std::ofstream(made.episodes) << kept;
    return made;
  }();
  const auto serial = RunTool(kNavEval, NavArgs(f, f.dir + "/serial", 150), f.dir);
  ASSERT_EQ(serial.exit_code, 0) << serial.err;
  const std::string expected = NavOutputs(f.dir + "/serial");
  const std::string csv = Slurp(f.dir + "/serial/episodes.csv");
  ASSERT_EQ(std::count(csv.begin(), csv.end(), '\n'), 11) << csv;
  ASSERT_NE(csv.find("success"), std::string::npos) << csv;
  ASSERT_TRUE(csv.find("collision") != std::string::npos ||
              csv.find("timeout") != std::string::npos)
      << csv;
  for (const char* threads : {"1", "2"}) {
    SCOPED_TRACE(threads);
    const std::string out = f.dir + "/mpi_t" + threads;
    const auto r =
        RunTool(Mpirun(2, kNavEval), NavArgs(f, out, 150) + " --threads " + threads, f.dir);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(NavOutputs(out), expected);
  }
}

TEST(NavEvalMpiTest, AnErrorIsSaidOnceAndWritesNothing) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("training_worlds.world"));
  const std::string dir = testing::TestTempDir();
  std::ofstream(dir + "/e.csv") << "start_x,start_y,start_yaw,goal_x,goal_y\n8,8,0,9,9\n";
  std::ofstream(dir + "/bad.lnet") << "not a program";
  const auto r = RunTool(Mpirun(2, kNavEval),
                         "--world " + ReferencePath("training_worlds.world") + " --episodes " +
                             dir + "/e.csv --model " + dir + "/bad.lnet -q --out " + dir + "/o",
                         dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Count(r.err, "nav-eval: error: "), 1) << r.err;
  EXPECT_NE(r.err.find("bad.lnet"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/o/episodes.csv"));
  // What needs the serial order is refused under mpirun, once.
  const auto states = RunTool(Mpirun(2, kNavEval),
                              "--world " + ReferencePath("training_worlds.world") + " --episodes " +
                                  dir + "/e.csv --model " + dir + "/bad.lnet --out " + dir +
                                  "/o --record-states " + dir + "/s.csv",
                              dir);
  EXPECT_NE(states.exit_code, 0);
  EXPECT_EQ(Count(states.err, "--record-states needs one process (not mpirun -np 2)"), 1)
      << states.err;
  EXPECT_FALSE(fs::exists(dir + "/s.csv"));
}

// Finds the process of `tool` with OMPI_COMM_WORLD_RANK=1 whose command line
// names `marker` (this test's files) and SIGKILLs it a second into its run.
bool KillRankOne(const std::string& tool, const std::string& marker) {
  for (int tries = 0; tries < 600; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    for (const auto& entry : fs::directory_iterator("/proc")) {
      const std::string pid = entry.path().filename().string();
      if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
      const std::string cmdline = Slurp(entry.path().string() + "/cmdline");
      if (cmdline.find(tool) != 0 || cmdline.find(marker) == std::string::npos) continue;
      const std::string env = Slurp(entry.path().string() + "/environ");
      if (env.find(std::string("OMPI_COMM_WORLD_RANK=1") + '\0') == std::string::npos) continue;
      std::this_thread::sleep_for(std::chrono::seconds(1));
      return ::kill(std::stoi(pid), SIGKILL) == 0;
    }
  }
  return false;
}

TEST(NavEvalMpiTest, KillingOneRankEndsTheRunWithAnErrorAndNoOutputFiles) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("training_worlds.world"));
  SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
  const NavFixture f = MakeNav(100);  // 400 long episodes: far longer than the test waits
  const std::string out = f.dir + "/killed";
  bool killed = false;
  std::thread killer([&] { killed = KillRankOne(kNavEval, f.episodes); });
  const auto r = RunTool(Mpirun(2, kNavEval), NavArgs(f, out, 1000), f.dir);
  killer.join();
  ASSERT_TRUE(killed) << "rank 1 was not found";
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("nav-eval: error: the run was stopped before it finished"),
            std::string::npos)
      << r.err;
  for (const char* file : {"episodes.csv", "summary.json", "routes.svg", "heatmap.svg"}) {
    EXPECT_FALSE(fs::exists(out + "/" + file)) << file;
  }
  if (fs::exists(out)) {
    EXPECT_TRUE(fs::is_empty(out)) << "left behind in " << out;
  }
}

// STATES.csv of `rows` rows of 24 probabilities (a fixed LCG).
void WriteStates(const std::string& path, int rows, int columns = 24) {
  std::ofstream out(path);
  for (int i = 0; i < columns; ++i) out << (i ? "," : "") << "p" << i;
  out << "\n";
  std::uint64_t x = 3;
  for (int r = 0; r < rows; ++r) {
    for (int i = 0; i < columns; ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      out << (i ? "," : "") << static_cast<double>((x >> 40) % 101) / 100.0;
    }
    out << "\n";
  }
}

struct VerifyFixture {
  std::string dir, lnet, checkpoint, states;
};

VerifyFixture MakeVerify() {
  VerifyFixture f;
  f.dir = testing::TestTempDir();
  f.checkpoint = ReferencePath("sddpg_bw_5_weights.p") + " " + ReferencePath("sddpg_bw_5_bias.p");
  f.lnet = f.dir + "/net.lnet";
  const auto compiled = RunTool(kSddpgc, "compile " + f.checkpoint + " -q -o " + f.lnet, f.dir);
  EXPECT_EQ(compiled.exit_code, 0) << compiled.err;
  // 700 states: two chunks on 2 ranks (512 + 188), so the blocks of both
  // ranks in both chunks are summed in order.
  f.states = f.dir + "/states.csv";
  WriteStates(f.states, 700);
  return f;
}

TEST(VerifyMpiTest, TwoRanksGiveTheSingleProcessReportByteForByte) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
  const VerifyFixture f = MakeVerify();
  const std::string args =
      "verify " + f.lnet + " --checkpoint " + f.checkpoint + " --states " + f.states + " --worst 8";
  const auto one = RunTool(kSddpgc, args + " --report " + f.dir + "/one.json", f.dir);
  ASSERT_TRUE(one.exit_code == 0 || one.exit_code == 2) << one.err;
  ASSERT_NE(one.out.find("verify: 700 inferences"), std::string::npos) << one.out;
  ASSERT_NE(one.out.find("worst inferences"), std::string::npos) << one.out;
  for (const char* threads : {"1", "2"}) {
    SCOPED_TRACE(threads);
    const std::string report = f.dir + "/mpi_t" + threads + ".json";
    const auto r =
        RunTool(Mpirun(2, kSddpgc), args + " --threads " + threads + " --report " + report, f.dir);
    EXPECT_EQ(r.exit_code, one.exit_code) << r.err;
    EXPECT_EQ(r.out, one.out);  // printed by rank 0 alone, once
    EXPECT_EQ(Slurp(report), Slurp(f.dir + "/one.json"));
  }
  // A criterion that fails exits 2 under mpirun too, with the same report.
  const auto strict = RunTool(Mpirun(2, kSddpgc), args + " --min-identical 1", f.dir);
  const auto strict_one = RunTool(kSddpgc, args + " --min-identical 1", f.dir);
  EXPECT_EQ(strict_one.exit_code, 2) << strict_one.out;
  EXPECT_EQ(strict.exit_code, 2) << strict.err;
  EXPECT_EQ(strict.out, strict_one.out);
}

TEST(VerifyMpiTest, AnErrorIsSaidOnceAndWritesNoReport) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
  const VerifyFixture f = MakeVerify();
  const std::string narrow = f.dir + "/narrow.csv";
  WriteStates(narrow, 4, 10);
  const std::string report = f.dir + "/bad.json";
  const auto r = RunTool(Mpirun(2, kSddpgc),
                         "verify " + f.lnet + " --checkpoint " + f.checkpoint + " --states " +
                             narrow + " --report " + report,
                         f.dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(Count(r.err, "sddpgc verify: error: "), 1) << r.err;
  EXPECT_NE(r.err.find("narrow.csv"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(report));
  // reset none carries state from one inference into the next: not on ranks.
  const auto none = RunTool(Mpirun(2, kSddpgc),
                            "verify " + f.lnet + " --checkpoint " + f.checkpoint + " --states " +
                                f.states + " --reset none --report " + report,
                            f.dir);
  EXPECT_EQ(none.exit_code, 1) << none.err;
  EXPECT_EQ(Count(none.err, "needs a reset policy that clears the state"), 1) << none.err;
  EXPECT_FALSE(fs::exists(report));
}

TEST(VerifyMpiTest, KillingOneRankEndsTheRunWithAnErrorAndNoReport) {
  SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
  const VerifyFixture f = MakeVerify();
  const std::string many = f.dir + "/many_states.csv";
  WriteStates(many, 100000);  // far longer than the test waits
  const std::string report = f.dir + "/killed.json";
  bool killed = false;
  std::thread killer([&] { killed = KillRankOne(kSddpgc, many); });
  const auto r = RunTool(Mpirun(2, kSddpgc),
                         "verify " + f.lnet + " --checkpoint " + f.checkpoint + " --states " +
                             many + " --report " + report,
                         f.dir);
  killer.join();
  ASSERT_TRUE(killed) << "rank 1 was not found";
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("sddpgc verify: error: the run was stopped before it finished"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(report));
  EXPECT_EQ(r.out.find("PASS"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace sddpg
