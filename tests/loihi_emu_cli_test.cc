// loihi-emu as a user runs it: the DESIGN.md contract, determinism and errors.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/traces.h"

namespace sddpg {
namespace {

const std::string kEmu = LOIHI_EMU_PATH;

// 2 inputs -> 2 outputs, output j reading input j with weight 1.
std::string WriteTinyProgram(const std::string& dir) {
  ir::SanModel model;
  model.num_inputs = 2;
  ir::SanLayer layer;
  layer.dense = {"out", 2, 2, {1.0f, 0.0f, 0.0f, 1.0f}, {0.0f, 0.0f}};
  model.layers = {layer};
  auto compiled = compiler::Compile(model, {});
  EXPECT_TRUE(compiled.ok());
  const std::string path = dir + "/tiny.lnet";
  EXPECT_TRUE(formats::WriteProgramFile(path, compiled->program).ok());
  return path;
}

TEST(LoihiEmuTest, StatesRunFollowsTheContract) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  ASSERT_TRUE(
      WriteFileAtomically(dir + "/states.csv", std::string("p0,p1\n1,0\n0,1\n0.5,0.5\n")).ok());
  const auto r = testing::RunTool(kEmu,
                                  "run " + program + " --states " + dir + "/states.csv --out " +
                                      dir + "/actions.csv --report " + dir + "/report.json" +
                                      " --report-svg " + dir + "/energy.svg",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string svg = testing::Slurp(dir + "/energy.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u) << svg.substr(0, 80);
  EXPECT_NE(svg.find("synaptic ops"), std::string::npos);
  EXPECT_NE(svg.find("core 0"), std::string::npos);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  const std::string actions = testing::Slurp(dir + "/actions.csv");
  // p = 1 spikes at every one of T = 5 steps and drives its wheel to 5/5
  // (0.5 m/s); p = 0 never spikes (0.05 m/s).
  EXPECT_EQ(actions.substr(0, actions.find('\n', actions.find('\n') + 1) + 1),
            "inference,count0,count1,left_mps,right_mps\n0,5,0,0.5,0.05\n")
      << actions;
  const auto report = nlohmann::json::parse(testing::Slurp(dir + "/report.json"));
  EXPECT_EQ(report["inferences"], 3);
  EXPECT_EQ(report["timesteps_per_inference"], 5);
  EXPECT_EQ(report["energy_profile"], "davies2018");
  // The energy figures are the counters times the profile (checked by value
  // in EnergyIsTheCountersTimesTheProfileConstants); here: they add up.
  const auto& energy = report["energy_uj_per_inference"];
  EXPECT_GT(energy["synaptic_ops"].get<double>(), 0);
  EXPECT_NEAR(energy["chip"].get<double>(),
              energy["synaptic_ops"].get<double>() + energy["compartment_updates"].get<double>() +
                  energy["spike_routing"].get<double>() + energy["barrier"].get<double>(),
              1e-12);
  EXPECT_NEAR(energy["total"].get<double>(),
              energy["chip"].get<double>() + energy["x86_host"].get<double>(), 1e-12);
  for (const char* key : {"chip", "host", "total"}) {
    EXPECT_TRUE(report["time_us_per_inference"].contains(key)) << key;
  }
  for (const char* key : {"synaptic_ops", "compartment_updates", "spikes", "hops"}) {
    EXPECT_TRUE(report["counters_per_inference"].contains(key)) << key;
  }
  EXPECT_TRUE(report.contains("inferences_per_second"));
  EXPECT_EQ(report["per_core"].size(), 1u);
  EXPECT_NE(r.out.find("uJ"), std::string::npos);
  EXPECT_NE(r.out.find("modelled"), std::string::npos);
}

// A program of the SDDPG actor's shape (24-256-256-256-2; SDDPG.md), with
// small made-up weights, compiled at `timesteps`.
std::string WriteSddpgShapedProgram(const std::string& dir, int timesteps) {
  ir::SanModel model;
  model.num_inputs = 24;
  const int sizes[] = {24, 256, 256, 256, 2};
  for (int l = 0; l < 4; ++l) {
    ir::SanLayer layer;
    const int in = sizes[l], out = sizes[l + 1];
    std::vector<float> w(static_cast<std::size_t>(in) * out);
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = static_cast<float>((i * 37 % 11) - 5) / 20;
    layer.dense = {"fc" + std::to_string(l + 1), in, out, w, std::vector<float>(out, 0.1f)};
    model.layers.push_back(layer);
  }
  compiler::CompileOptions options;
  options.timesteps = timesteps;
  auto compiled = compiler::Compile(model, options);
  EXPECT_TRUE(compiled.ok()) << compiled.status().ToString();
  const std::string path = dir + "/sddpg_t" + std::to_string(timesteps) + ".lnet";
  EXPECT_TRUE(formats::WriteProgramFile(path, compiled->program).ok());
  return path;
}

std::string StatesCsv(int inputs, int rows) {
  std::string csv;
  for (int i = 0; i < inputs; ++i) csv += (i ? ",p" : "p") + std::to_string(i);
  csv += "\n";
  for (int r = 0; r < rows; ++r) {
    for (int i = 0; i < inputs; ++i) csv += (i ? ",0." : "0.") + std::to_string((r + i) % 10);
    csv += "\n";
  }
  return csv;
}

// The printed line of a label, e.g. "  inferences per second ...".
std::string LineOf(const std::string& out, const std::string& label) {
  const std::size_t at = out.find("  " + label);
  if (at == std::string::npos) return "";
  return out.substr(at, out.find('\n', at) - at);
}

TEST(LoihiEmuTest, FunctionalTimingPrintsNoModelledRate) {
  // --timing functional models no chip time, so neither the chip time, the
  // total nor a rate is printed as a number, and REPORT.json has null there
  // (the host time, calibrated, still is).
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv", StatesCsv(2, 3)).ok());
  const auto r = testing::RunTool(kEmu,
                                  "run " + program + " --states " + dir +
                                      "/states.csv --timing functional --report " + dir + "/f.json",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string rate = LineOf(r.out, "inferences per second");
  EXPECT_NE(rate.find(" - "), std::string::npos) << rate;
  EXPECT_NE(rate.find("not modelled"), std::string::npos) << rate;
  EXPECT_EQ(r.out.find("inferences/s (modelled"), std::string::npos) << r.out;
  EXPECT_NE(LineOf(r.out, "chip ").find("not modelled (--timing functional)"), std::string::npos)
      << r.out;
  EXPECT_NE(LineOf(r.out, "host: embedded x86 + channel").find("calibrated to SDDPG Table II"),
            std::string::npos)
      << r.out;
  const auto report = nlohmann::json::parse(testing::Slurp(dir + "/f.json"));
  EXPECT_TRUE(report["inferences_per_second"].is_null());
  EXPECT_TRUE(report["time_us_per_inference"]["chip"].is_null());
  EXPECT_TRUE(report["time_us_per_inference"]["total"].is_null());
  EXPECT_GT(report["time_us_per_inference"]["host"].get<double>(), 0.0);
  EXPECT_EQ(report["time_us_per_inference"]["chip_modelled"], false);
  EXPECT_NE(report["inferences_per_second_basis"].get<std::string>().find("not modelled"),
            std::string::npos);
}

TEST(LoihiEmuTest, CycleTimingRateIsChipPlusHostWithLabels) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv", StatesCsv(2, 3)).ok());
  const auto r = testing::RunTool(
      kEmu, "run " + program + " --states " + dir + "/states.csv --report " + dir + "/c.json", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = nlohmann::json::parse(testing::Slurp(dir + "/c.json"));
  const auto& time = report["time_us_per_inference"];
  const double chip = time["chip"], host = time["host"], total = time["total"];
  EXPECT_GT(chip, 0.0);
  EXPECT_GT(host, 0.0);
  EXPECT_DOUBLE_EQ(total, chip + host);
  EXPECT_DOUBLE_EQ(report["inferences_per_second"].get<double>(), 1e6 / (chip + host));
  EXPECT_EQ(report["energy_profile"], "davies2018");  // the default
  EXPECT_NE(LineOf(r.out, "chip ").find("modelled (cycle-level timing, profile davies2018"),
            std::string::npos)
      << r.out;
  EXPECT_NE(LineOf(r.out, "total   ").find("modelled chip + calibrated host"), std::string::npos)
      << r.out;
  EXPECT_NE(LineOf(r.out, "inferences per second")
                .find("1e6 / total time: modelled chip (profile davies2018) + calibrated host"),
            std::string::npos)
      << r.out;
  // Not the SDDPG actor: no Table II row.
  EXPECT_EQ(r.out.find("SDDPG paper"), std::string::npos) << r.out;
  EXPECT_FALSE(report.contains("paper_measured"));
  EXPECT_EQ(report["sddpg_actor"], false);
}

TEST(LoihiEmuTest, TableTwoRowOnlyForTheSddpgActorAtAMeasuredT) {
  // Table II measured T = 5, 10, 25, 50 (5: 15.53 uJ, 453 inferences/s).
  const std::string dir = testing::TestTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv", StatesCsv(24, 2)).ok());
  for (const int t : {5, 7}) {
    const std::string program = WriteSddpgShapedProgram(dir, t);
    const auto r = testing::RunTool(
        kEmu, "run " + program + " --states " + dir + "/states.csv --report " + dir + "/r.json",
        dir);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto report = nlohmann::json::parse(testing::Slurp(dir + "/r.json"));
    EXPECT_EQ(report["sddpg_actor"], true);
    if (t == 5) {
      EXPECT_NE(r.out.find("SDDPG paper, Table II, Loihi T = 5: 15.53 uJ per inference, 453 "
                           "inferences/s (measured on Kapoho Bay"),
                std::string::npos)
          << r.out;
      ASSERT_TRUE(report.contains("paper_measured"));
      EXPECT_EQ(report["paper_measured"]["timesteps"], 5);
      EXPECT_DOUBLE_EQ(report["paper_measured"]["energy_uj_per_inference"].get<double>(), 15.53);
    } else {
      EXPECT_EQ(r.out.find("SDDPG paper"), std::string::npos) << r.out;
      EXPECT_FALSE(report.contains("paper_measured"));
    }
  }
}

// What a user reads off the energy report, worked out independently: the
// counters of a one-inference run by hand, and each energy term as those
// counters times Davies et al. 2018 Table 2's per-event costs (LOIHI.md:
// synaptic op 23.6 pJ, compartment update 81 active / 52 inactive, spike
// within a tile 1.7, hops 3.0 east-west / 4.0 north-south; no separate
// spike, message-out or message-in cost), not with the emulator's energy code.
TEST(LoihiEmuTest, EnergyIsTheCountersTimesTheProfileConstants) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  // Input 0 spikes at all T = 5 steps, input 1 never.
  std::string spikes = "inference,t,i0,i1\n";
  for (int t = 1; t <= 5; ++t) spikes += "0," + std::to_string(t) + ",1,0\n";
  ASSERT_TRUE(WriteFileAtomically(dir + "/spikes.csv", spikes).ok());
  const auto r = testing::RunTool(kEmu,
                                  "run " + program + " --spikes " + dir + "/spikes.csv --out " +
                                      dir + "/actions.csv --energy-profile davies2018 --report " +
                                      dir + "/report.json -q",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = nlohmann::json::parse(testing::Slurp(dir + "/report.json"));
  EXPECT_EQ(report["energy_profile"], "davies2018");
  ASSERT_EQ(report["inferences"], 1);
  ASSERT_EQ(report["per_core"].size(), 1u);
  const auto& c = report["per_core"][0]["counters_total"];
  auto count = [&](const char* name) { return c[name].get<double>(); };
  // By hand: the host sends 10 spikes, 5 into relay 0 and the bias train's
  // 5 into the layer's bias neuron (one synapse each: 10 synaptic ops). Relay
  // 0, the bias neuron and output 0 spike at every step (weight 1 against
  // V_th 0.5; the bias neuron as the host drives it), relay 1 and output 1
  // never: 15 spikes. Relay 0's list has one entry (output 0) and the bias
  // neuron's lists none (b = 0): 5 more synaptic ops, 15 in all.
  EXPECT_EQ(count("host_spikes_in"), 10);
  EXPECT_EQ(count("synaptic_ops"), 15);
  EXPECT_EQ(count("spikes_out"), 15);
  EXPECT_EQ(count("hops_east_west") + count("hops_north_south") + count("hops_inter_chip"), 0);

  const double synaptic_uj = 23.6e-6 * count("synaptic_ops");
  const double compartment_uj =
      81e-6 * count("compartment_updates_active") + 52e-6 * count("compartment_updates_inactive");
  const double routing_uj = 1.7e-6 * count("messages_within_tile") +
                            3.0e-6 * count("hops_east_west") + 4.0e-6 * count("hops_north_south");
  const auto& energy = report["energy_uj_per_inference"];
  EXPECT_NEAR(energy["synaptic_ops"].get<double>(), synaptic_uj, 1e-12);
  EXPECT_NEAR(energy["compartment_updates"].get<double>(), compartment_uj, 1e-12);
  EXPECT_NEAR(energy["spike_routing"].get<double>(), routing_uj, 1e-12);
  EXPECT_EQ(energy["barrier"].get<double>(), 0.0);  // no source publishes barrier energy
  EXPECT_NEAR(energy["chip"].get<double>(), synaptic_uj + compartment_uj + routing_uj, 1e-12);
  // Every compartment is visited once per step, active or not.
  EXPECT_EQ(count("compartment_updates_active") + count("compartment_updates_inactive"),
            count("barrier_syncs") *
                static_cast<double>(formats::ReadProgramFile(program)->cores[0]->num_compartments));
  EXPECT_GT(count("compartment_updates_active"), 0);
}

TEST(LoihiEmuTest, SameSeedGivesByteIdenticalOutputs) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  ASSERT_TRUE(
      WriteFileAtomically(dir + "/states.csv", std::string("p0,p1\n0.3,0.7\n0.5,0.5\n0.9,0.1\n"))
          .ok());
  for (const char* timing : {"functional", "cycle"}) {
    std::string outputs[2];
    for (int run = 0; run < 2; ++run) {
      const std::string tag = std::to_string(run);
      const auto r = testing::RunTool(
          kEmu,
          "run " + program + " --states " + dir + "/states.csv --seed 7 --timing " + timing +
              " --out " + dir + "/a" + tag + ".csv --report " + dir + "/r" + tag + ".json",
          dir);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      outputs[run] =
          testing::Slurp(dir + "/a" + tag + ".csv") + testing::Slurp(dir + "/r" + tag + ".json");
    }
    EXPECT_EQ(outputs[0], outputs[1]) << timing;
  }
}

TEST(LoihiEmuTest, ExplicitSpikesAndLayerTrace) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  // Input 0 spikes at t = 1 only. In integer units (scale 255, vth 128 * 64 =
  // 8192): u = 16320, v = 16320 spikes; u = 8160, v = 8160 does not (the
  // float model's v = 0.5 is not > 0.5 either); u = 4080, v = 6120 + 4080 =
  // 10200 spikes; then v = 2040, 2550: no more. So 2 of 5, left wheel
  // 2/5 * 0.45 + 0.05 = 0.23 m/s, and the one layer fired 2 spikes.
  std::string spikes = "inference,t,i0,i1\n";
  for (int t = 1; t <= 5; ++t) spikes += "0," + std::to_string(t) + (t == 1 ? ",1,0\n" : ",0,0\n");
  ASSERT_TRUE(WriteFileAtomically(dir + "/spikes.csv", spikes).ok());
  const auto r = testing::RunTool(kEmu,
                                  "run " + program + " --spikes " + dir + "/spikes.csv --out " +
                                      dir + "/actions.csv --trace-layers --timing functional",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto actions = formats::ReadActionsCsv(dir + "/actions.csv", 2, 1);
  ASSERT_TRUE(actions.ok()) << actions.status().ToString();
  ASSERT_EQ(actions->rows.size(), 1u);
  EXPECT_EQ(actions->rows[0].counts, (std::vector<int>{2, 0}));
  EXPECT_NEAR(actions->rows[0].left_mps, 0.23, 1e-12);
  EXPECT_NEAR(actions->rows[0].right_mps, 0.05, 1e-12);
  EXPECT_EQ(actions->rows[0].layer_spikes, (std::vector<std::int64_t>{2}));
}

TEST(LoihiEmuTest, BadInputsGetOneClearError) {
  const std::string dir = testing::TestTempDir();
  const std::string program = WriteTinyProgram(dir);
  ASSERT_TRUE(WriteFileAtomically(dir + "/wide.csv", std::string("p0,p1,p2\n0,0,0\n")).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/range.csv", std::string("p0,p1\n0.5,1.5\n")).ok());
  struct Case {
    std::string args, expect;
  };
  const Case cases[] = {
      {"run " + program + " --states " + dir + "/wide.csv --out " + dir + "/o.csv", "wide.csv"},
      {"run " + program + " --states " + dir + "/range.csv --out " + dir + "/o.csv",
       "range.csv:2:2"},
      {"run " + dir + "/missing.lnet --states " + dir + "/range.csv", "missing.lnet"},
      {"run " + dir + "/wide.csv --states " + dir + "/range.csv --out " + dir + "/o.csv",
       "not an lnet file"},
  };
  for (const Case& c : cases) {
    const auto r = testing::RunTool(kEmu, c.args, dir);
    EXPECT_NE(r.exit_code, 0) << c.args;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/o.csv")) << c.args;
  }
}

TEST(LoihiEmuTest, NewerSchemaVersionIsRefused) {
  const std::string dir = testing::TestTempDir();
  flatbuffers::FlatBufferBuilder fbb;
  lnet::ProgramBuilder builder(fbb);
  builder.add_schema_version(ir::kLnetSchemaVersion + 1);
  fbb.Finish(builder.Finish(), ir::kLnetFileIdentifier);
  const std::string path = dir + "/future.lnet";
  ASSERT_TRUE(WriteFileAtomically(path, std::span(fbb.GetBufferPointer(), fbb.GetSize())).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/s.csv", std::string("p0,p1\n0,0\n")).ok());
  const auto r = testing::RunTool(kEmu, "run " + path + " --states " + dir + "/s.csv", dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("newer than this reader"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace sddpg

#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/x86_host/encoder.h"

namespace sddpg {
namespace {

// Issue 5 acceptance: through the CLI, explicit spikes reproduce the
// bit-exactness result: the same counts as the dequantized float reference
// (binary units, runtime/dequantize.h) on at least 99.5 % of inferences.
TEST(LoihiEmuTest, ExplicitSpikesMatchTheDequantizedFloatModel) {
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  SDDPG_REQUIRE_REFERENCE(weights);
  const std::string dir = testing::TestTempDir();
  auto model = formats::ReadSddpgCheckpoint(weights, testing::ReferencePath("sddpg_bw_5_bias.p"));
  ASSERT_TRUE(model.ok());
  auto compiled = compiler::Compile(*model, {});
  ASSERT_TRUE(compiled.ok());
  ASSERT_TRUE(formats::WriteProgramFile(dir + "/net.lnet", compiled->program).ok());
  auto layers = compiler::Quantize(*model, {});
  ASSERT_TRUE(layers.ok());
  auto dequantized = fidelity::DequantizeModel(*model, *layers, fidelity::DequantizeUnits::kBinary);
  ASSERT_TRUE(dequantized.ok()) << dequantized.status().ToString();
  auto reference = fidelity::FloatReferenceExecutor::Create(*dequantized);
  ASSERT_TRUE(reference.ok());

  // 400 inferences of Poisson spikes from robot-like probabilities.
  constexpr int kInferences = 400, kT = 5, kInputs = 24;
  ir::SpikesTrace trace;
  trace.num_inputs = kInputs;
  trace.timesteps = kT;
  trace.num_inferences = kInferences;
  trace.spikes.resize(static_cast<std::size_t>(kInferences) * kT * kInputs);
  Xoshiro256 rng(99);
  x86_host::PoissonEncoder encoder(5);
  std::vector<float> p(kInputs);
  for (int n = 0; n < kInferences; ++n) {
    for (float& x : p) x = static_cast<float>(rng.NextUniform());
    for (int t = 0; t < kT; ++t) {
      encoder.Encode(p, std::span(trace.spikes).subspan((n * kT + t) * kInputs, kInputs));
    }
  }
  ASSERT_TRUE(formats::WriteSpikesCsv(dir + "/spikes.csv", trace).ok());
  const auto r =
      testing::RunTool(kEmu,
                       "run " + dir + "/net.lnet --spikes " + dir +
                           "/spikes.csv --timing functional -q --out " + dir + "/actions.csv",
                       dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto actions = formats::ReadActionsCsv(dir + "/actions.csv", 2);
  ASSERT_TRUE(actions.ok()) << actions.status().ToString();
  ASSERT_EQ(actions->rows.size(), static_cast<std::size_t>(kInferences));
  int identical = 0;
  fidelity::FloatInference inference;
  for (int n = 0; n < kInferences; ++n) {
    ASSERT_TRUE(
        reference
            ->Run(std::span(trace.spikes).subspan(n * kT * kInputs, kT * kInputs), kT, &inference)
            .ok());
    const auto counts = inference.output_counts();
    identical += actions->rows[n].counts[0] == counts[0] && actions->rows[n].counts[1] == counts[1];
  }
  EXPECT_GE(identical, kInferences * 995 / 1000) << identical << " of " << kInferences;
}

}  // namespace
}  // namespace sddpg

#include "sddpg/formats/pickle_writer.h"

namespace sddpg {
namespace {

// `loihi-emu reference`: the float SAN (SDDPG.md 1: V_th 0.5, d_c 0.5,
// d_v 0.75, reset to 0) on explicit spikes, by hand. W = diag(0.3, 0.6),
// b = (0.1, 0); input 0 spikes at all 5 steps, input 1 at step 1 only.
//   neuron 0: c = 0.4, 0.6, 0.7, 0.75, 0.775; v = 0.4, 0.3 + 0.6 = 0.9 (spike),
//             then v = c: 0.7, 0.75, 0.775 (spikes): 4 spikes
//   neuron 1: c = 0.6, 0.3, 0.15, 0.075, 0.0375; v = 0.6 (spike), 0.3, 0.375,
//             0.35625, 0.3046875: 1 spike
// Wheels: 0.05 + 0.45 x 4/5 = 0.41 and 0.05 + 0.45 x 1/5 = 0.14 m/s. The
// compiled program run on the emulator gives the same counts (every v is far
// from the threshold, so the 8-bit quantization cannot flip a spike).
TEST(LoihiEmuReferenceTest, FloatModelOnExplicitSpikesByHand) {
  const std::string dir = testing::TestTempDir();
  const ir::DenseLayer layer{"layer0", 2, 2, {0.3f, 0.0f, 0.0f, 0.6f}, {0.1f, 0.0f}};
  ASSERT_TRUE(formats::WriteSddpgCheckpoint(std::span(&layer, 1), dir + "/w.p", dir + "/b.p").ok());
  std::string spikes = "inference,t,i0,i1\n";
  for (int t = 1; t <= 5; ++t) spikes += "0," + std::to_string(t) + (t == 1 ? ",1,1\n" : ",1,0\n");
  ASSERT_TRUE(WriteFileAtomically(dir + "/spikes.csv", spikes).ok());

  const auto r = testing::RunTool(kEmu,
                                  "reference " + dir + "/w.p " + dir + "/b.p --spikes " + dir +
                                      "/spikes.csv --out " + dir + "/ref.csv --trace-layers",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("float reference: 2-2, T = 5, 1 inferences"), std::string::npos) << r.out;
  auto actions = formats::ReadActionsCsv(dir + "/ref.csv", 2, 1);
  ASSERT_TRUE(actions.ok()) << actions.status().ToString();
  ASSERT_EQ(actions->rows.size(), 1u);
  EXPECT_EQ(actions->rows[0].counts, (std::vector<int>{4, 1}));
  EXPECT_NEAR(actions->rows[0].left_mps, 0.41, 1e-12);
  EXPECT_NEAR(actions->rows[0].right_mps, 0.14, 1e-12);
  EXPECT_EQ(actions->rows[0].layer_spikes, (std::vector<std::int64_t>{5}));

  // The compiled program on the emulator, on the same spikes.
  auto model = formats::ReadSddpgCheckpoint(dir + "/w.p", dir + "/b.p");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto compiled = compiler::Compile(*model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  ASSERT_TRUE(formats::WriteProgramFile(dir + "/net.lnet", compiled->program).ok());
  const auto emu = testing::RunTool(
      kEmu, "run " + dir + "/net.lnet --spikes " + dir + "/spikes.csv --out " + dir + "/emu.csv -q",
      dir);
  ASSERT_EQ(emu.exit_code, 0) << emu.err;
  auto emu_actions = formats::ReadActionsCsv(dir + "/emu.csv", 2, 0);
  ASSERT_TRUE(emu_actions.ok()) << emu_actions.status().ToString();
  EXPECT_EQ(emu_actions->rows[0].counts, (std::vector<int>{4, 1}));
}

TEST(LoihiEmuReferenceTest, StatesAreSeededAndBadInputIsOneError) {
  const std::string dir = testing::TestTempDir();
  const ir::DenseLayer layer{"layer0", 2, 2, {0.3f, 0.0f, 0.0f, 0.6f}, {0.1f, 0.0f}};
  ASSERT_TRUE(formats::WriteSddpgCheckpoint(std::span(&layer, 1), dir + "/w.p", dir + "/b.p").ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv",
                                  std::string("p0,p1\n0.5,0.5\n0.9,0.1\n0.2,0.7\n0,1\n"))
                  .ok());
  const std::string base = "reference " + dir + "/w.p " + dir + "/b.p --states " + dir +
                           "/states.csv -q --seed 9 --out " + dir;
  const auto a = testing::RunTool(kEmu, base + "/a.csv", dir);
  const auto b = testing::RunTool(kEmu, base + "/b.csv", dir);
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_TRUE(a.out.empty()) << a.out;
  const std::string first = testing::Slurp(dir + "/a.csv");
  EXPECT_EQ(first, testing::Slurp(dir + "/b.csv"));
  // Last row: p = 0 never spikes and p = 1 spikes at every step, so output 1
  // gets c = 0.6, 0.9, 1.05, ... and v = c after each reset: 5 spikes.
  auto actions = formats::ReadActionsCsv(dir + "/a.csv", 2, 0);
  ASSERT_TRUE(actions.ok()) << actions.status().ToString();
  ASSERT_EQ(actions->rows.size(), 4u);
  EXPECT_EQ(actions->rows[3].counts[1], 5);

  // Neither --states nor --spikes; a states file of the wrong width.
  auto r = testing::RunTool(kEmu, "reference " + dir + "/w.p " + dir + "/b.p", dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(r.err.empty());
  ASSERT_TRUE(WriteFileAtomically(dir + "/wide.csv", std::string("p0,p1,p2\n0,0,0\n")).ok());
  r = testing::RunTool(kEmu,
                       "reference " + dir + "/w.p " + dir + "/b.p --states " + dir +
                           "/wide.csv --out " + dir + "/o.csv",
                       dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("wide.csv"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/o.csv"));
}

// A read-out program (an LIF layer, then an LI read-out: the graph of
// tests/nir_readout_test.cc built directly) through the CLI: --out holds the
// final voltage and --out-trace every step's, in float units. The chip's
// integers were worked by hand there: output 0's v = 9216, 3840, 8000, 7024,
// 14484 and output 1's 0, 14272, 27024, 18220, 13665 q units, over the
// readout scale 255 * 2^6 = 16320.
// The read-out program of the two tests below, written to dir/li.lnet.
void WriteReadoutProgram(const std::string& dir) {
  ir::SanModel model;
  model.num_inputs = 2;
  model.timesteps = 5;
  ir::SanLayer hidden;
  hidden.dense = {"fc1", 2, 2, {1.5f, 0.0f, 0.6f, 0.6f}, {0.0f, 0.25f}};
  hidden.neuron = {1.0f, 0.0f, 0.5f};
  ir::SanLayer readout;
  readout.dense = {"fc2", 2, 2, {0.5f, -0.25f, 0.125f, 1.0f}, {0.0625f, -0.125f}};
  readout.neuron = {0.0f, 0.0f, 0.75f};
  readout.neuron.readout = true;
  model.layers = {hidden, readout};
  compiler::CompileOptions options;
  options.timesteps = 5;
  auto compiled = compiler::Compile(model, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  ASSERT_TRUE(formats::WriteProgramFile(dir + "/li.lnet", compiled->program).ok());
}

// The hand-worked sample's rows of EVENTS.csv, as sample `s`.
std::string HandWorkedSample(int s) {
  std::string rows;
  const char* steps[] = {"1,1,0", "2,0,1", "3,1,1", "4,0,0", "5,1,0"};
  for (const char* step : steps) rows += std::to_string(s) + "," + step + "\n";
  return rows;
}

TEST(LoihiEmuTest, EventsRunOfAReadoutWritesVoltagesInFloatUnits) {
  const std::string dir = testing::TestTempDir();
  WriteReadoutProgram(dir);
  ASSERT_TRUE(WriteFileAtomically(dir + "/ev.csv", "sample,t,i0,i1\n" + HandWorkedSample(0)).ok());
  const auto r = testing::RunTool(kEmu,
                                  "run " + dir + "/li.lnet --events " + dir + "/ev.csv --out " +
                                      dir + "/out.csv --out-trace " + dir + "/trace.csv",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto values = [](const std::string& line) {
    std::vector<double> v;
    std::size_t at = 0;
    while (at <= line.size()) {
      const std::size_t comma = std::min(line.find(',', at), line.size());
      v.push_back(std::strtod(line.substr(at, comma - at).c_str(), nullptr));
      at = comma + 1;
    }
    return v;
  };
  const auto lines = [](const std::string& text) {
    std::vector<std::string> out;
    std::size_t at = 0;
    for (std::size_t nl; (nl = text.find('\n', at)) != std::string::npos; at = nl + 1) {
      out.push_back(text.substr(at, nl - at));
    }
    return out;
  };
  const double scale = 255.0 * 64.0;
  const auto out = lines(testing::Slurp(dir + "/out.csv"));
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0], "sample,o0,o1");
  EXPECT_EQ(values(out[1]), (std::vector<double>{0, 14484 / scale, 13665 / scale}));
  const auto trace = lines(testing::Slurp(dir + "/trace.csv"));
  ASSERT_EQ(trace.size(), 6u);
  EXPECT_EQ(trace[0], "sample,t,o0,o1");
  const double v[5][2] = {{9216, 0}, {3840, 14272}, {8000, 27024}, {7024, 18220}, {14484, 13665}};
  for (int t = 1; t <= 5; ++t) {
    EXPECT_EQ(values(trace[t]), (std::vector<double>{0, static_cast<double>(t), v[t - 1][0] / scale,
                                                     v[t - 1][1] / scale}))
        << trace[t];
  }
}

// `run --events --timing functional --batch N`: the samples in lanes of the
// batched engine write OUT.csv, TRACE.csv and REPORT.json byte for byte as
// --batch 1 does. Five ragged samples (the hand-worked one as samples 0 and
// 3, whose final read-outs are 14484 and 13665 q units over 16320), in 2
// lanes (T = 5 pairs, T = 3 and 2 alone) and in 64 (fewer samples: 5).
TEST(LoihiEmuTest, EventsInLanesWriteTheFilesOfOneAtATime) {
  const std::string dir = testing::TestTempDir() + "/lanes";
  std::filesystem::create_directories(dir);
  WriteReadoutProgram(dir);
  const std::string events =
      "sample,t,i0,i1\n" + HandWorkedSample(0) + "1,1,1,1\n1,2,1,1\n1,3,0,1\n" +
      "2,1,0,1\n2,2,1,0\n2,3,1,1\n2,4,1,1\n2,5,0,1\n" + HandWorkedSample(3) + "4,1,1,0\n4,2,1,1\n";
  ASSERT_TRUE(WriteFileAtomically(dir + "/ev.csv", events).ok());
  const auto run = [&](const std::string& batch) {
    const std::string stem = dir + "/b" + batch;
    const auto r = testing::RunTool(
        kEmu,
        "run " + dir + "/li.lnet --events " + dir + "/ev.csv --timing functional --batch " + batch +
            " --out " + stem + ".csv --out-trace " + stem + "_trace.csv --report " + stem + ".json",
        dir);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return r.out;
  };
  EXPECT_EQ(run("1").find("batched"), std::string::npos);
  EXPECT_NE(run("2").find("batched in 2 lanes"), std::string::npos);
  EXPECT_NE(run("64").find("batched in 5 lanes"), std::string::npos);
  for (const char* suffix : {".csv", "_trace.csv", ".json"}) {
    const std::string one = testing::Slurp(dir + "/b1" + suffix);
    EXPECT_FALSE(one.empty()) << suffix;
    EXPECT_EQ(testing::Slurp(dir + "/b2" + suffix), one) << suffix;
    EXPECT_EQ(testing::Slurp(dir + "/b64" + suffix), one) << suffix;
  }
  // Rows 1 and 4 of OUT.csv (after the header): samples 0 and 3.
  std::istringstream out(testing::Slurp(dir + "/b2.csv"));
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(out, line);) {
    std::vector<double> values;
    std::istringstream fields(line);
    for (std::string field; std::getline(fields, field, ',');) {
      values.push_back(std::strtod(field.c_str(), nullptr));
    }
    rows.push_back(values);
  }
  ASSERT_EQ(rows.size(), 6u);
  for (int s : {0, 3}) {
    EXPECT_EQ(rows[s + 1],
              (std::vector<double>{static_cast<double>(s), 14484 / 16320.0, 13665 / 16320.0}))
        << "sample " << s;
  }
}

// `run --events --report`: the energy per sample by category, per core and
// per layer, each part adding up to the whole, and the compartment updates
// the chip must have made: every compartment of every core once per chip
// step (T + pipeline depth steps a sample), active or not.
TEST(LoihiEmuTest, EventsReportHasEnergyPerCoreAndPerLayer) {
  const std::string dir = testing::TestTempDir();
  ir::SanModel model;
  model.num_inputs = 3;
  model.timesteps = 6;
  ir::SanLayer hidden;
  hidden.dense = {"fc1",
                  3,
                  4,
                  {1.5f, 0.0f, 0.6f, 0.6f, -0.5f, 1.2f, 0.3f, 0.9f, 0.0f, 1.1f, 0.4f, 0.2f},
                  {0.0f, 0.25f, 0.0f, 0.1f}};
  hidden.neuron = {1.0f, 0.0f, 0.5f};
  ir::SanLayer out;
  out.dense = {"fc2", 4, 2, {0.8f, -0.25f, 0.5f, 1.0f, 0.3f, 0.7f, -0.4f, 0.9f}, {0.0f, 0.0f}};
  out.neuron = {1.0f, 0.0f, 0.5f};
  model.layers = {hidden, out};
  compiler::CompileOptions options;
  options.timesteps = 6;
  auto compiled = compiler::Compile(model, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  const ir::Program& program = compiled->program;
  ASSERT_TRUE(formats::WriteProgramFile(dir + "/p.lnet", program).ok());
  std::string events = "sample,t,i0,i1,i2\n";
  for (int s = 0; s < 3; ++s) {
    for (int t = 1; t <= 6; ++t) {
      events += std::to_string(s) + "," + std::to_string(t) + "," + std::to_string((t + s) % 2) +
                "," + std::to_string(t % 3 == 0) + ",1\n";
    }
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/ev.csv", events).ok());
  const auto r = testing::RunTool(
      kEmu, "run " + dir + "/p.lnet --events " + dir + "/ev.csv --report " + dir + "/r.json", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("dynamic energy per sample by layer"), std::string::npos) << r.out;
  const auto report = nlohmann::json::parse(testing::Slurp(dir + "/r.json"));
  EXPECT_EQ(report["samples"], 3);
  const double total = report["energy_uj_per_sample"]["total"];
  EXPECT_GT(total, 0.0);
  EXPECT_NE(std::string(report["energy_basis"]).find("modelled"), std::string::npos);
  double cores_total = 0;
  std::uint64_t updates = 0;
  for (const auto& core : report["per_core"]) {
    cores_total += static_cast<double>(core["energy_uj_per_sample"]["total"]);
    updates += static_cast<std::uint64_t>(core["counters_total"]["compartment_updates_active"]) +
               static_cast<std::uint64_t>(core["counters_total"]["compartment_updates_inactive"]);
  }
  EXPECT_EQ(report["per_core"].size(), program.cores.size());
  EXPECT_NEAR(cores_total, total, 1e-9 * total);
  std::uint64_t compartments = 0;
  for (const auto& core : program.cores) compartments += core->num_compartments;
  const std::uint64_t steps = 6 + static_cast<std::uint64_t>(report["pipeline_depth"]);
  EXPECT_EQ(updates, compartments * steps * 3);
  double layers_total = 0;
  std::vector<std::string> names;
  for (const auto& layer : report["per_layer"]) {
    layers_total += static_cast<double>(layer["energy_uj_per_sample"]["total"]);
    names.push_back(layer["name"]);
  }
  EXPECT_NEAR(layers_total, total, 1e-9 * total);  // barrier energy is 0 in both profiles
  EXPECT_NE(std::find(names.begin(), names.end(), "fc1"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "fc2"), names.end());
  EXPECT_GT(static_cast<double>(report["chip_steps_per_second"]), 0.0);
  // The HTML page is the controller's; with --events it is refused, nothing written.
  const auto html = testing::RunTool(kEmu,
                                     "run " + dir + "/p.lnet --events " + dir + "/ev.csv --html " +
                                         dir + "/x.html --report " + dir + "/x.json",
                                     dir);
  EXPECT_NE(html.exit_code, 0);
  EXPECT_NE(html.err.find("--html"), std::string::npos) << html.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.json"));
}

}  // namespace
}  // namespace sddpg
