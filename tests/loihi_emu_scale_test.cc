// loihi-emu across threads and MPI ranks, as a user runs it: `--threads 2`
// and `mpirun -np 2 loihi-emu run ...` must write byte-identical ACTIONS.csv
// and REPORT.json (counters, energy, modelled time) to the single-thread
// run, on the SDDPG actor in all three placements and on a two-chip
// synthetic program; a killed rank ends the run with a clear error and no
// output file. Built twice: loihi_emu_scale_test (threads, the default
// suite) and, in a build with MPI, loihi_emu_mpi_test with
// SDDPG_SCALE_TEST_MPI=1 (the ranks; labels slow and mpi, CI step `mpi`).
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <utility>

#include <gtest/gtest.h>

#include "cli_util.h"

namespace sddpg {
namespace {

const std::string kEmu = LOIHI_EMU_PATH;
const std::string kSddpgc = SDDPGC_PATH;

// mpirun as root in a container: --allow-run-as-root; 2 ranks on a machine
// that may have fewer free slots: --oversubscribe.
std::string Mpirun(int ranks) {
  return std::string(MPIRUN_PATH) + " --oversubscribe --allow-run-as-root -np " +
         std::to_string(ranks) + " " + kEmu;
}

void WriteStates(const std::string& path, int rows) {
  std::ofstream out(path);
  for (int i = 0; i < 24; ++i) out << (i ? "," : "") << "p" << i;
  out << "\n";
  std::uint64_t x = 7;
  for (int r = 0; r < rows; ++r) {
    for (int i = 0; i < 24; ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      out << (i ? "," : "") << static_cast<double>((x >> 40) % 101) / 100.0;
    }
    out << "\n";
  }
}

std::string CompileSddpg(const std::string& dir, const std::string& placement) {
  const std::string out = dir + "/sddpg_" + placement + ".lnet";
  const auto r = testing::RunTool(kSddpgc,
                                  "compile " + testing::ReferencePath("sddpg_bw_5_weights.p") +
                                      " " + testing::ReferencePath("sddpg_bw_5_bias.p") +
                                      " --placement " + placement + " -q -o " + out,
                                  dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return out;
}

std::string SyntheticTwoChips(const std::string& dir) {
  const std::string out = dir + "/two_chips.lnet";
  const auto r = testing::RunTool(
      kEmu, "synthetic --chips 2 --neurons-per-core 24 --synapses-per-list 8 -q -o " + out, dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return out;
}

// Runs `launcher run program ...` and returns ACTIONS.csv + REPORT.json.
std::string RunOutputs(const std::string& launcher, const std::string& program,
                       const std::string& states, const std::string& extra, const std::string& dir,
                       const std::string& tag) {
  const std::string out = dir + "/actions_" + tag + ".csv";
  const std::string report = dir + "/report_" + tag + ".json";
  const auto r = testing::RunTool(launcher,
                                  "run " + program + " --states " + states + " --out " + out +
                                      " --report " + report + " -q " + extra,
                                  dir);
  EXPECT_EQ(r.exit_code, 0) << launcher << " " << extra << ": " << r.err;
  return testing::Slurp(out) + "\n--- report\n" + testing::Slurp(report);
}

// rows: inferences per run (a two-chip epoch is 261 steps, and ranks that
// share 2 busy cores under --oversubscribe step slowly).
// quick: the cycle-level timing only, and no threads within the ranks (the
// two-chip program under MPI, where each step costs six collectives between
// processes that share two busy cores).
void ExpectIdenticalAcrossLaunchers(const std::string& program, const std::string& dir,
                                    bool with_mpi, int rows, bool quick = false) {
  const std::string states = dir + "/states.csv";
  WriteStates(states, rows);
  for (const char* timing : {"cycle", "functional"}) {
    if (quick && std::string(timing) == "functional") continue;
    const std::string t = std::string("--timing ") + timing;
    const std::string one = RunOutputs(kEmu, program, states, t, dir, "one");
    ASSERT_NE(one.find("inference,count0,count1"), std::string::npos) << one.substr(0, 200);
    ASSERT_NE(one.find("\"per_core\""), std::string::npos);
    if (!with_mpi) {
      EXPECT_EQ(RunOutputs(kEmu, program, states, t + " --threads 2", dir, "t2"), one) << timing;
      EXPECT_EQ(RunOutputs(kEmu, program, states, t + " --threads 5", dir, "t5"), one) << timing;
    } else {
      EXPECT_EQ(RunOutputs(Mpirun(2), program, states, t, dir, "mpi2"), one) << timing;
      if (!quick) {
        EXPECT_EQ(RunOutputs(Mpirun(2), program, states, t + " --threads 2", dir, "mpi2t2"), one)
            << timing;
      }
    }
  }
}

#if !SDDPG_SCALE_TEST_MPI
TEST(LoihiEmuScaleTest, ThreadsGiveTheSingleThreadOutputsOnSddpgInAllPlacements) {
  const std::string dir = testing::TestTempDir();
  for (const char* placement : {"pack", "spread", "reference"}) {
    SCOPED_TRACE(placement);
    ExpectIdenticalAcrossLaunchers(CompileSddpg(dir, placement), dir, false, 12);
  }
}

TEST(LoihiEmuScaleTest, ThreadsGiveTheSingleThreadOutputsOnATwoChipProgram) {
  const std::string dir = testing::TestTempDir();
  ExpectIdenticalAcrossLaunchers(SyntheticTwoChips(dir), dir, false, 4);
}

// sddpgc compile --board: the preset's chips, as --chips would give them.
TEST(LoihiEmuScaleTest, CompileBoardPresetIsItsChipCount) {
  SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_weights.p"));
  const std::string dir = testing::TestTempDir();
  const std::string pair = testing::ReferencePath("sddpg_bw_5_weights.p") + " " +
                           testing::ReferencePath("sddpg_bw_5_bias.p");
  const auto compile = [&](const std::string& placement_args, const std::string& name) {
    return testing::RunTool(kSddpgc,
                            "compile " + pair + " --no-source-provenance -q " + placement_args +
                                " -o " + dir + "/" + name + ".lnet --report " + dir + "/" + name +
                                ".json",
                            dir);
  };
  for (const auto& [board, chips] : {std::pair{"nahuku32", 32}, std::pair{"kapoho_bay", 2}}) {
    ASSERT_EQ(compile(std::string("--board ") + board, board).exit_code, 0) << board;
    const std::string by_chips = "chips" + std::to_string(chips);
    ASSERT_EQ(compile("--chips " + std::to_string(chips), by_chips).exit_code, 0);
    EXPECT_EQ(testing::Slurp(dir + "/" + board + ".lnet"),
              testing::Slurp(dir + "/" + by_chips + ".lnet"))
        << board;
    EXPECT_NE(
        testing::Slurp(dir + "/" + board + ".json").find("\"chips\": " + std::to_string(chips)),
        std::string::npos)
        << board;
  }
  const auto unknown = compile("--board nahuku64", "unknown");
  EXPECT_NE(unknown.exit_code, 0);
  EXPECT_NE(unknown.err.find("unknown board profile 'nahuku64'"), std::string::npos) << unknown.err;
  EXPECT_NE(unknown.err.find("nahuku32"), std::string::npos) << unknown.err;  // the known ones
  const auto both = compile("--board nahuku32 --chips 2", "both");
  EXPECT_NE(both.exit_code, 0);
  EXPECT_NE(both.err.find("excludes"), std::string::npos) << both.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/unknown.lnet"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/both.lnet"));
}

#else
TEST(LoihiEmuMpiTest, TwoMpiRanksGiveTheSingleProcessOutputsOnSddpgInAllPlacements) {
  const std::string dir = testing::TestTempDir();
  for (const char* placement : {"pack", "spread", "reference"}) {
    SCOPED_TRACE(placement);
    ExpectIdenticalAcrossLaunchers(CompileSddpg(dir, placement), dir, true, 6);
  }
}

TEST(LoihiEmuMpiTest, TwoMpiRanksGiveTheSingleProcessOutputsOnATwoChipProgram) {
  const std::string dir = testing::TestTempDir();
  ExpectIdenticalAcrossLaunchers(SyntheticTwoChips(dir), dir, true, 2, /*quick=*/true);
}

TEST(LoihiEmuMpiTest, KillingOneRankEndsTheRunWithAnErrorAndNoOutputFiles) {
  const std::string dir = testing::TestTempDir();
  const std::string program = SyntheticTwoChips(dir);
  const std::string states = dir + "/many.csv";
  WriteStates(states, 100000);  // far longer than the test waits
  const std::string out = dir + "/killed.csv";
  const std::string report = dir + "/killed.json";
  std::filesystem::remove(out);
  std::filesystem::remove(report);
  // The program path names this run's processes (the directory is this test's).
  bool killed = false;
  std::thread killer([&] {
    // Find rank 1 of this run by its environment and SIGKILL it once it runs.
    for (int tries = 0; tries < 600 && !killed; ++tries) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
        const std::string pid = entry.path().filename().string();
        if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
        const std::string cmdline = testing::Slurp(entry.path().string() + "/cmdline");
        if (cmdline.find(kEmu) != 0 || cmdline.find(program) == std::string::npos) continue;
        const std::string env = testing::Slurp(entry.path().string() + "/environ");
        if (env.find(std::string("OMPI_COMM_WORLD_RANK=1") + '\0') == std::string::npos) continue;
        std::this_thread::sleep_for(std::chrono::seconds(1));  // well into the run
        killed = ::kill(std::stoi(pid), SIGKILL) == 0;
        break;
      }
    }
  });
  const auto r = testing::RunTool(
      Mpirun(2), "run " + program + " --states " + states + " --out " + out + " --report " + report,
      dir);
  killer.join();
  ASSERT_TRUE(killed) << "rank 1 was not found";
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("loihi-emu run: error: the run was stopped before it finished"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("rank 1"), std::string::npos) << r.err;  // mpirun names the dead rank
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(report));
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find("killed."), std::string::npos)
        << "left behind: " << entry.path();
  }
}
#endif  // SDDPG_SCALE_TEST_MPI

}  // namespace
}  // namespace sddpg
