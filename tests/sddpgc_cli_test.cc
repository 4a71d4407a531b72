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

// `verify --events` prints its report as text; --report and --json write
// the --states report, so with --events they are one clear error (not
// silently ignored) and nothing is written.
TEST(SddpgcVerifyTest, EventsRefuseTheStatesReportOptions) {
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir() + "/verify_events";
  std::filesystem::create_directories(dir);
  const std::string pair = weights + " " + testing::ReferencePath("sddpg_bw_5_bias.p");
  const auto compiled = RunTool(kSddpgc, "compile " + pair + " -q -o " + dir + "/net.lnet", dir);
  ASSERT_EQ(compiled.exit_code, 0) << compiled.err;
  std::string events = "sample,t";
  for (int i = 0; i < 24; ++i) events += ",i" + std::to_string(i);
  for (int t = 1; t <= 5; ++t) {
    events += "\n0," + std::to_string(t);
    for (int i = 0; i < 24; ++i) events += (i + t) % 3 == 0 ? ",1" : ",0";
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/ev.csv", events + "\n").ok());
  const std::string verify =
      "verify " + dir + "/net.lnet --checkpoint " + pair + " --events " + dir + "/ev.csv";
  const auto printed = RunTool(kSddpgc, verify, dir);
  EXPECT_TRUE(printed.exit_code == 0 || printed.exit_code == 2) << printed.err;
  EXPECT_NE(printed.out.find("samples"), std::string::npos) << printed.out;
  for (const std::string& option : {"--report " + dir + "/r.json", std::string("--json")}) {
    const auto r = RunTool(kSddpgc, verify + " " + option, dir);
    EXPECT_EQ(r.exit_code, 1) << option;
    EXPECT_NE(r.err.find("with --events the report is printed as text"), std::string::npos)
        << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/r.json"));
}

}  // namespace
}  // namespace sddpg

namespace sddpg {
namespace {

using testing::ReferencePath;
using testing::RunTool;
const std::string kSddpgcNir = SDDPGC_PATH;

// ------------------------------------------------------- NIR (issue 9)

// `sddpgc inspect NET.lnet` without its first two lines (the program's path
// and the provenance, which name the source files).
std::string InspectBody(const std::string& lnet, const std::string& dir) {
  const auto r = RunTool(kSddpgcNir, "inspect " + lnet, dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::string body = r.out;
  for (int line = 0; line < 2; ++line) body.erase(0, body.find('\n') + 1);
  return body;
}

TEST(SddpgcNirTest, ExportThenCompileMatchesThePickleCompile) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const std::string pair = weights + " " + ReferencePath("sddpg_bw_5_bias.p");
  auto r = RunTool(kSddpgcNir, "export-nir " + pair + " -o " + dir + "/t5.nir", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("NIR graph 24-256-256-256-2, 4 CubaLIF layer(s), dt = 0.0001 s"),
            std::string::npos)
      << r.out;
  r = RunTool(kSddpgcNir, "compile " + dir + "/t5.nir -o " + dir + "/from_nir.lnet", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("(nir-hdf5)"), std::string::npos) << r.out;
  r = RunTool(kSddpgcNir, "compile " + pair + " -o " + dir + "/from_pickles.lnet -q", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string nir_body = InspectBody(dir + "/from_nir.lnet", dir);
  EXPECT_NE(nir_body.find("layer0  256 x 24    466.1779    233"), std::string::npos) << nir_body;
  EXPECT_EQ(nir_body, InspectBody(dir + "/from_pickles.lnet", dir));

  // Without the source-dependent provenance the two programs are the same
  // bytes: the acceptance test of the round trip.
  r = RunTool(kSddpgcNir,
              "compile " + dir + "/t5.nir --no-source-provenance -q -o " + dir + "/nir_bare.lnet",
              dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunTool(kSddpgcNir,
              "compile " + pair + " --no-source-provenance -q -o " + dir + "/pickles_bare.lnet",
              dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bare = testing::Slurp(dir + "/nir_bare.lnet");
  EXPECT_GT(bare.size(), 700000u);
  EXPECT_TRUE(bare == testing::Slurp(dir + "/pickles_bare.lnet"));
  // And the provenance did name the sources when it was kept.
  EXPECT_NE(testing::Slurp(dir + "/from_nir.lnet").find("t5.nir"), std::string::npos);
  EXPECT_EQ(bare.find("t5.nir"), std::string::npos);

  // The NIR export is the same float network: verifying the pickles' program
  // against it gives exactly the figures of verifying against the pickles.
  {
    std::ofstream states(dir + "/states.csv");
    states << "p0";
    for (int i = 1; i < 24; ++i) states << ",p" << i;
    states << "\n";
    for (int n = 0; n < 30; ++n) {
      states << 0.03 * n << ",0," << 0.2 + 0.02 * n << ",0.6,0.1,0";
      for (int i = 6; i < 24; ++i) states << "," << 0.05 * ((n + i) % 9);
      states << "\n";
    }
  }
  const std::string verify =
      "verify " + dir + "/from_pickles.lnet --states " + dir + "/states.csv --json --checkpoint ";
  const auto via_nir = RunTool(kSddpgcNir, verify + dir + "/t5.nir", dir);
  const auto via_pickles = RunTool(kSddpgcNir, verify + pair, dir);
  EXPECT_NE(via_nir.out.find("\"inferences\": 30"), std::string::npos)
      << via_nir.out << via_nir.err;
  EXPECT_EQ(via_nir.out, via_pickles.out);
  EXPECT_EQ(via_nir.exit_code, via_pickles.exit_code);
}

TEST(SddpgcNirTest, NirDtMustMatchTheExport) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const std::string pair = weights + " " + ReferencePath("sddpg_bw_5_bias.p");
  auto r =
      RunTool(kSddpgcNir, "export-nir " + pair + " --nir-dt 0.001 -o " + dir + "/ms.nir -q", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  // Read with its own dt the file gives the SDDPG decays (dU 2047, dV 1024) ...
  r = RunTool(kSddpgcNir, "compile " + dir + "/ms.nir --nir-dt 0.001 -o " + dir + "/a.lnet", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("layer0  256x24     466.1779  233      2047/1024 0.500000,0.7500"),
            std::string::npos)
      << r.out;
  // ... and with snnTorch's default 1e-4 s other dynamics: d_c = 1 - 0.1/2 =
  // 0.95 (dU 204), d_v = 1 - 0.1/4 = 0.975 (dV 102), and the gain
  // (r dt/tau_mem)(w_in dt/tau_syn) = (4 * 0.1/4)(2 * 0.1/2) = 1/100 shrinks
  // every weight, so the scale grows 100-fold (466.18 -> 46617.80).
  r = RunTool(kSddpgcNir, "compile " + dir + "/ms.nir --nir-dt 1e-4 -o " + dir + "/b.lnet", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("layer0  256x24     46617.7951 23309    204/102   0.949951,0.9751"),
            std::string::npos)
      << r.out;
  // Without --nir-dt the export's /node/metadata/dt (1e-3) is used.
  r = RunTool(kSddpgcNir, "compile " + dir + "/ms.nir -o " + dir + "/c.lnet", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("layer0  256x24     466.1779  233      2047/1024 0.500000,0.7500"),
            std::string::npos)
      << r.out;
}

// `sddpgc inspect X.nir`. The NIR export of the reference pickles shows the
// same network as the pickles themselves (the table from the shape line on
// is identical), with the format and the NIR conversions named; a benchmark
// graph from the NIR paper (12 inputs, 7 classes, a recurrent CubaLIF layer:
// ../shared/reference/nir/README.md) reads with its recurrence; the NIR 0.1
// layout is refused with the file and the version named.
std::string FromShapeLine(const std::string& text) {
  const std::size_t at = text.find("spiking actor network");
  return at == std::string::npos ? "" : text.substr(at);
}

TEST(SddpgcNirTest, InspectNirShowsTheSameNetworkAsItsSource) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  const std::string pair = weights + " " + ReferencePath("sddpg_bw_5_bias.p");
  auto r = RunTool(kSddpgcNir, "export-nir " + pair + " -o " + dir + "/t5.nir -q", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto nir = RunTool(kSddpgcNir, "inspect " + dir + "/t5.nir", dir);
  ASSERT_EQ(nir.exit_code, 0) << nir.err;
  const auto pickles = RunTool(kSddpgcNir, "inspect " + pair, dir);
  ASSERT_EQ(pickles.exit_code, 0) << pickles.err;
  EXPECT_NE(nir.out.find("t5.nir (nir-hdf5)"), std::string::npos) << nir.out;
  EXPECT_NE(nir.out.find("conversion: NIR 1.0.0 graph discretised with dt = 0.0001 s"),
            std::string::npos)
      << nir.out;
  ASSERT_FALSE(FromShapeLine(nir.out).empty()) << nir.out;
  EXPECT_EQ(FromShapeLine(nir.out), FromShapeLine(pickles.out));
  const auto json = RunTool(kSddpgcNir, "inspect --json " + dir + "/t5.nir", dir);
  ASSERT_EQ(json.exit_code, 0) << json.err;
  EXPECT_NE(json.out.find("\"format\": \"nir-hdf5\""), std::string::npos) << json.out;
  EXPECT_NE(json.out.find("\"shape\": \"24-256-256-256-2\""), std::string::npos) << json.out;
}

TEST(SddpgcNirTest, InspectNirBenchmarkGraphsAndOldLayout) {
  const std::string braille = testing::SharedReferencePath("nir/braille_noDelay_bias_zero.nir");
  SDDPG_REQUIRE_REFERENCE(braille);
  const std::string dir = testing::TestTempDir();
  const auto r = RunTool(kSddpgcNir, "inspect " + braille, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("(nir-hdf5)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("spiking actor network 12-"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("-7, T = 5"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("recurrent weights"), std::string::npos) << r.out;

  const std::string norse = testing::SharedReferencePath("nir/lif_norse.nir");
  SDDPG_REQUIRE_REFERENCE(norse);
  // Marked 0.1.1 but in the 0.2 layout: the layout decides, not the version
  // string (issue 15). Norse's LIF has tau_mem = 2.5 ms, so at dt = 0.1 ms
  // d_v = 1 - dt/tau = 0.96 and the input gain r dt/tau = 0.04.
  const auto old = RunTool(kSddpgcNir, "inspect " + norse, dir);
  ASSERT_EQ(old.exit_code, 0) << old.err;
  EXPECT_NE(old.out.find("NIR 0.1.1 graph discretised with dt = 0.0001 s"), std::string::npos)
      << old.out;
  EXPECT_NE(old.out.find("spiking actor network 1-1, T = 5"), std::string::npos) << old.out;
  EXPECT_NE(old.out.find("d_v = 0.9599"), std::string::npos) << old.out;
  EXPECT_NE(old.out.find("r dt/tau = 0.04"), std::string::npos) << old.out;
}

TEST(SddpgcNirTest, ExportErrorsLeaveNoFile) {
  const std::string dir = testing::TestTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/junk.p", std::string("junk")).ok());
  auto r = RunTool(kSddpgcNir, "export-nir " + dir + "/junk.p -o " + dir + "/out.nir", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("sddpgc export-nir: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("junk.p"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out.nir"));
}

TEST(SddpgcNirTest, TimeConstantsShorterThanDtAreRefused) {
  const std::string weights = ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  auto r = RunTool(kSddpgcNir,
                   "export-nir " + weights + " " + ReferencePath("sddpg_bw_5_bias.p") + " -o " +
                       dir + "/t5.nir -q",
                   dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunTool(kSddpgcNir, "compile " + dir + "/t5.nir --nir-dt 0.01 -o " + dir + "/x.lnet", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("node 'lif0': tau_syn = 0.0002 s is shorter than dt = 0.01 s"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.lnet"));
}

}  // namespace
}  // namespace sddpg
