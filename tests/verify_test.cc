// sddpgc verify (issue 7): the program's integers read back from its cores,
// the three-way comparison on a hand-worked network, the reference network
// on closed-loop robot states, and the deliberately broken programs it must
// reject.
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/program_layers.h"
#include "sddpg/fidelity/verify.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/formats/traces.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg::runtime {
namespace {

using testing::ReferencePath;
using testing::RunTool;
using testing::TestTempDir;

ir::SanLayer Layer(const std::string& name, int inputs, int outputs, std::vector<float> weights,
                   std::vector<float> bias) {
  ir::SanLayer l;
  l.dense.name = name;
  l.dense.inputs = inputs;
  l.dense.outputs = outputs;
  l.dense.weights = std::move(weights);
  l.dense.bias = std::move(bias);
  return l;
}

// 2 inputs -> 2 -> 1, SDDPG neuron defaults.
ir::SanModel TwoLayerModel() {
  ir::SanModel m;
  m.num_inputs = 2;
  m.timesteps = 5;
  m.layers.push_back(Layer("fc1", 2, 2, {0.5f, -0.25f, 0.1f, 0.3f}, {0.05f, -0.5f}));
  m.layers.push_back(Layer("fc2", 2, 1, {0.8f, -0.4f}, {0.2f}));
  return m;
}

// Split sign (8-bit magnitudes, 255 at most), rounding half to even:
// Layer 0: max |W, b| = 0.5, scale 510: 255, -127.5 -> -128, 51, 153; bias
// 25.5 -> 26, -255; vth 255. Layer 1: max 0.8, scale 318.75: 255, -127.5 ->
// -128; bias 63.75 -> 64; vth round(159.375) = 159.
TEST(ExtractQuantizedLayersTest, ReadsTheIntegersBackFromTheCores) {
  auto compiled = compiler::Compile(TwoLayerModel(), {});
  ASSERT_OK(compiled.status());
  auto layers = fidelity::ExtractQuantizedLayers(compiled->program);
  ASSERT_OK(layers.status());
  ASSERT_EQ(layers->size(), 2u);
  EXPECT_EQ((*layers)[0].weights, (std::vector<std::int32_t>{255, -128, 51, 153}));
  EXPECT_EQ((*layers)[1].weights, (std::vector<std::int32_t>{255, -128}));
  EXPECT_EQ((*layers)[0].bias, (std::vector<std::int32_t>{26, -255}));
  EXPECT_EQ((*layers)[1].bias, (std::vector<std::int32_t>{64}));
  EXPECT_EQ((*layers)[0].neuron_vth_mant, (std::vector<std::int32_t>{255, 255}));
  EXPECT_EQ((*layers)[1].neuron_vth_mant, (std::vector<std::int32_t>{159}));
  EXPECT_DOUBLE_EQ((*layers)[0].neuron_scale[0], 510.0);
  EXPECT_EQ((*layers)[0].report.decay_u, 2047);
  EXPECT_EQ((*layers)[0].report.decay_v, 1024);
}

// A negative weight exponent halves a stored weight with the engine's
// per-synapse floor: 255 -> 127, -128 -> -64, the bias 64 -> 32.
TEST(ExtractQuantizedLayersTest, NegativeExponentsRoundLikeTheEngine) {
  auto compiled = compiler::Compile(TwoLayerModel(), {});
  ASSERT_OK(compiled.status());
  // Every axon whose list lands on a layer-1 neuron gets weight_exp -1.
  for (auto& core : compiled->program.cores) {
    std::vector<bool> layer1(core->num_compartments, false);
    for (const auto& slice : core->slices) {
      if (slice->role != lnet::SliceRole::Neuron || slice->layer != 1) continue;
      for (std::uint32_t i = 0; i < slice->count; ++i) layer1[slice->first_compartment + i] = true;
    }
    for (std::uint32_t a = 0; a < core->num_input_axons; ++a) {
      const auto first = core->axon_synapse_offset[a], last = core->axon_synapse_offset[a + 1];
      if (first == last || !layer1[core->synapses[first].compartment()]) continue;
      const lnet::SynapseFormat f = core->axon_format[a];
      core->axon_format[a] = lnet::SynapseFormat(f.sign_mode(), -1, f.weight_bits(), f.encoding());
    }
  }
  auto layers = fidelity::ExtractQuantizedLayers(compiled->program);
  ASSERT_OK(layers.status());
  EXPECT_EQ((*layers)[1].weights, (std::vector<std::int32_t>{127, -64}));
  EXPECT_EQ((*layers)[1].bias, (std::vector<std::int32_t>{32}));
  EXPECT_EQ((*layers)[0].weights, (std::vector<std::int32_t>{255, -128, 51, 153}));
}

// Mixed sign: one signed axon whose 8-bit weights step by 2, so the largest
// magnitude is 254 and layer 0's scale 254 / 0.5 = 508: 0.5 -> 254 and every
// weight read back is even and within one step of 508 w.
TEST(ExtractQuantizedLayersTest, MixedSignWeightsComeBackInStepsOfTwo) {
  compiler::CompileOptions options;
  options.sign_handling = compiler::SignHandling::kMixed;
  const ir::SanModel model = TwoLayerModel();
  auto compiled = compiler::Compile(model, options);
  ASSERT_OK(compiled.status());
  auto layers = fidelity::ExtractQuantizedLayers(compiled->program);
  ASSERT_OK(layers.status());
  EXPECT_DOUBLE_EQ((*layers)[0].neuron_scale[0], 508.0);
  EXPECT_EQ((*layers)[0].weights[0], 254);
  for (std::size_t i = 0; i < 4; ++i) {
    const std::int32_t w = (*layers)[0].weights[i];
    EXPECT_EQ(w % 2, 0) << w;
    EXPECT_LE(std::abs(w - 508.0 * model.layers[0].dense.weights[i]), 2.0) << i;
  }
}

TEST(ExtractQuantizedLayersTest, RefusesANativeBias) {
  auto compiled = compiler::Compile(TwoLayerModel(), {});
  ASSERT_OK(compiled.status());
  for (auto& core : compiled->program.cores) {
    for (const auto& slice : core->slices) {
      if (slice->role != lnet::SliceRole::Neuron || slice->layer != 1) continue;
      auto& p = core->profiles[core->compartment_profile[slice->first_compartment]];
      p = lnet::CompartmentProfile(p.decay_u(), p.decay_v(), p.vth_mant(), 3, 0, p.refract_delay(),
                                   p.neg_vm_limit(), p.pos_vm_limit());
    }
  }
  EXPECT_STATUS(fidelity::ExtractQuantizedLayers(compiled->program).status(),
                StatusCode::kUnimplemented, "native compartment bias");
}

// One input that always spikes (p = 1) into one neuron with w = 0.5004:
//  float:   c(1) = 0.5004 > 0.5, so it spikes at every step: 5 spikes.
//  integer: scale 255 / 0.5004 = 509.59, w = 255, vth = round(254.8) = 255;
//           step 1: v = 255, not > 255; step 2: u = 127 + 255 = 382,
//           v = 191 + 382 > 255 (spike); steps 3..5 spike: 4 spikes.
// So every inference differs by 1 / 5 in its one action, and the emulator
// equals its own integers.
TEST(VerifyTest, HandWorkedQuantizationErrorIsReportedAndJudged) {
  ir::SanModel m;
  m.num_inputs = 1;
  m.timesteps = 5;
  m.layers.push_back(Layer("fc1", 1, 1, {0.5004f}, {0.0f}));
  auto compiled = compiler::Compile(m, {});
  ASSERT_OK(compiled.status());
  ir::StatesTrace states;
  states.num_inputs = 1;
  states.probabilities.assign(40, 1.0f);
  auto report = fidelity::Verify(compiled->program, m, states, {});
  ASSERT_OK(report.status());
  EXPECT_EQ(report->inferences, 40);
  EXPECT_DOUBLE_EQ(report->emulator_vs_float.outputs.mean_action_error, 0.2);
  EXPECT_DOUBLE_EQ(report->emulator_vs_float.outputs.identical_fraction, 0.0);
  EXPECT_DOUBLE_EQ(report->emulator_vs_float.layers[0].mean_spikes_a, 4.0);
  EXPECT_DOUBLE_EQ(report->emulator_vs_float.layers[0].mean_spikes_b, 5.0);
  EXPECT_EQ(report->emulator_vs_float.layers[0].max_abs_diff, 1);
  EXPECT_DOUBLE_EQ(report->emulator_vs_dequantized.outputs.identical_fraction, 1.0);
  EXPECT_DOUBLE_EQ(report->dequantized_vs_float.outputs.mean_action_error, 0.2);
  ASSERT_EQ(report->worst.size(), 5u);
  EXPECT_EQ(report->worst[0].inference, 0);
  EXPECT_EQ(report->worst[0].emulator_counts, (std::vector<int>{4}));
  EXPECT_EQ(report->worst[0].float_counts, (std::vector<int>{5}));
  ASSERT_EQ(report->failures.size(), 2u);
  EXPECT_NE(report->failures[0].find("mean action error 0.2000 exceeds"), std::string::npos);
  EXPECT_NE(report->failures[1].find("identical output counts 0.00 %"), std::string::npos);

  // With w = 0.6 both spike at every step: nothing to report.
  m.layers[0].dense.weights = {0.6f};
  auto exact = compiler::Compile(m, {});
  ASSERT_OK(exact.status());
  auto clean = fidelity::Verify(exact->program, m, states, {});
  ASSERT_OK(clean.status());
  EXPECT_TRUE(clean->passed());
  EXPECT_DOUBLE_EQ(clean->emulator_vs_float.outputs.mean_action_error, 0.0);
  EXPECT_TRUE(clean->worst.empty());
}

TEST(VerifyTest, MismatchedInputsAreRefused) {
  auto compiled = compiler::Compile(TwoLayerModel(), {});
  ASSERT_OK(compiled.status());
  ir::StatesTrace states;
  states.num_inputs = 3;
  states.probabilities.assign(6, 0.5f);
  EXPECT_STATUS(fidelity::Verify(compiled->program, TwoLayerModel(), states, {}).status(),
                StatusCode::kInvalidArgument, "states have 3 columns, the network 2 inputs");
  ir::SanModel other = TwoLayerModel();
  other.layers.pop_back();
  states.num_inputs = 2;
  states.probabilities.assign(4, 0.5f);
  EXPECT_STATUS(fidelity::Verify(compiled->program, other, states, {}).status(),
                StatusCode::kInvalidArgument, "program has 2 layers, the checkpoint 1");
}

// ------------------------------------------------------- reference network

class VerifyReferenceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SDDPG_REQUIRE_REFERENCE(ReferencePath("sddpg_bw_5_weights.p"));
    dir_ = TestTempDir();
    weights_ = ReferencePath("sddpg_bw_5_weights.p");
    bias_ = ReferencePath("sddpg_bw_5_bias.p");
    checkpoint_ = weights_ + " " + bias_;
  }

  // Closed-loop robot states: nav-eval's float backend over a few generated
  // training-world episodes, recording every inference's probabilities.
  std::string RecordStates(int per_env) {
    const std::string world = ReferencePath("training_worlds.world");
    const auto gen =
        RunTool(kNavEval,
                "--world " + world + " --generate all --count " + std::to_string(per_env) +
                    " --seed 3 --episodes " + dir_ + "/episodes.csv -q",
                dir_);
    EXPECT_EQ(gen.exit_code, 0) << gen.err;
    const auto run = RunTool(
        kNavEval,
        "--world " + world + " --episodes " + dir_ + "/episodes.csv --backend float --checkpoint " +
            checkpoint_ + " --out " + dir_ + "/eval --record-states " + dir_ + "/states.csv -q",
        dir_);
    EXPECT_EQ(run.exit_code, 0) << run.err;
    return dir_ + "/states.csv";
  }

  static constexpr const char* kSddpgc = SDDPGC_PATH;
  static constexpr const char* kNavEval = NAV_EVAL_PATH;
  std::string dir_, weights_, bias_, checkpoint_;
};

// The default suite verifies a few hundred states; verify_slow_test (LABELS
// slow) the acceptance run of at least 5 000 (13 episodes per
// environment).
#ifdef SDDPG_VERIFY_SLOW
constexpr int kEpisodesPerEnv = 13;
constexpr int kMinInferences = 5000;
#else
constexpr int kEpisodesPerEnv = 2;
constexpr int kMinInferences = 100;
#endif

TEST_F(VerifyReferenceTest, ReferenceProgramPassesOnRobotStates) {
  const std::string states = RecordStates(kEpisodesPerEnv);
  const auto compile =
      RunTool(kSddpgc, "compile " + checkpoint_ + " -o " + dir_ + "/net.lnet -q", dir_);
  ASSERT_EQ(compile.exit_code, 0) << compile.err;
  const auto r = RunTool(kSddpgc,
                         "verify " + dir_ + "/net.lnet --checkpoint " + checkpoint_ + " --states " +
                             states + " --report " + dir_ + "/verify.json",
                         dir_);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("PASS"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(testing::Slurp(dir_ + "/verify.json"));
  EXPECT_GE(j["inferences"].get<int>(), kMinInferences);
  EXPECT_TRUE(j["passed"].get<bool>());
  // The emulator against its own integers in exact arithmetic: at least the
  // issue's 0.995 (docs/FIDELITY.md: every difference is a truncated decay).
  EXPECT_GE(j["emulator_vs_dequantized"]["outputs"]["identical_fraction"].get<double>(), 0.995);
  EXPECT_LE(j["emulator_vs_float"]["outputs"]["mean_action_error"].get<double>(), 0.03);
  EXPECT_EQ(j["emulator_vs_float"]["layers"].size(), 4u);
}

// A program whose layer-1 thresholds were doubled after compilation (as a
// compiler bug or a hand edit would): the emulator still equals its own
// integers, so the report pins the error on the program, not the chip.
TEST_F(VerifyReferenceTest, MisScaledProgramFailsLoudly) {
  const std::string states = RecordStates(1);
  auto model = formats::ReadSddpgCheckpoint(weights_, bias_);
  ASSERT_OK(model.status());
  auto compiled = compiler::Compile(*model, {});
  ASSERT_OK(compiled.status());
  for (auto& core : compiled->program.cores) {
    for (const auto& slice : core->slices) {
      if (slice->role != lnet::SliceRole::Neuron || slice->layer != 1) continue;
      for (std::uint32_t i = 0; i < slice->count; ++i) {
        auto& p = core->profiles[core->compartment_profile[slice->first_compartment + i]];
        p = lnet::CompartmentProfile(p.decay_u(), p.decay_v(), 2 * 302, p.bias_mant(), p.bias_exp(),
                                     p.refract_delay(), p.neg_vm_limit(), p.pos_vm_limit());
      }
    }
  }
  ASSERT_OK(formats::WriteProgramFile(dir_ + "/bad.lnet", compiled->program));
  const auto r = RunTool(kSddpgc,
                         "verify " + dir_ + "/bad.lnet --checkpoint " + checkpoint_ + " --states " +
                             states + " --json",
                         dir_);
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["passed"].get<bool>());
  EXPECT_GT(j["emulator_vs_float"]["outputs"]["mean_action_error"].get<double>(), 0.03);
  EXPECT_DOUBLE_EQ(j["emulator_vs_dequantized"]["outputs"]["identical_fraction"].get<double>(),
                   1.0);
  // Layer 0 is untouched; layer 1 with half its firing is where it breaks.
  EXPECT_GT(j["emulator_vs_float"]["layers"][0]["identical_fraction"].get<double>(), 0.95);
  EXPECT_LT(j["emulator_vs_float"]["layers"][1]["identical_fraction"].get<double>(), 0.7);
  EXPECT_NE(j["failures"][0].get<std::string>().find("mean action error"), std::string::npos);
}

// Per-neuron scaling under the chip's register limits: every core holds at
// most 8 distinct thresholds (the validator refuses more, and the compiler
// splits cores to stay within them), and the action error on closed-loop
// robot states stays below per-layer scaling's.
TEST_F(VerifyReferenceTest, PerNeuronScalingFitsTheRegistersAndBeatsPerLayer) {
  const std::string states = RecordStates(kEpisodesPerEnv);
  double error[2] = {0, 0};
  const char* scaling[2] = {"per-layer", "per-neuron"};
  for (int k = 0; k < 2; ++k) {
    const std::string net = dir_ + "/" + scaling[k] + ".lnet";
    const auto compile = RunTool(
        kSddpgc, "compile " + checkpoint_ + " -o " + net + " -q --scaling " + scaling[k], dir_);
    ASSERT_EQ(compile.exit_code, 0) << compile.err;
    // Reading validates, register limits included.
    auto program = formats::ReadProgramFile(net);
    ASSERT_OK(program.status());
    for (const auto& core : program->cores) {
      std::set<int> thresholds;
      for (const auto& p : core->profiles) thresholds.insert(p.vth_mant());
      EXPECT_LE(thresholds.size(), 8u) << scaling[k] << " core " << core->id;
    }
    const auto r = RunTool(
        kSddpgc,
        "verify " + net + " --checkpoint " + checkpoint_ + " --states " + states + " --json", dir_);
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_GE(j["inferences"].get<int>(), kMinInferences);
    error[k] = j["emulator_vs_float"]["outputs"]["mean_action_error"].get<double>();
    // The emulator still equals the program's own integers.
    EXPECT_GE(j["emulator_vs_dequantized"]["outputs"]["identical_fraction"].get<double>(), 0.995)
        << scaling[k];
  }
  EXPECT_LT(error[1], error[0]) << "per-neuron " << error[1] << " vs per-layer " << error[0];
}

TEST_F(VerifyReferenceTest, CompileWithQuickVerifyAndBadInputs) {
  const std::string states = RecordStates(1);
  const auto r = RunTool(kSddpgc,
                         "compile " + checkpoint_ + " -o " + dir_ + "/net.lnet --verify " + states +
                             " --verify-limit 200 --report " + dir_ + "/report.json",
                         dir_);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("verify: 200 inferences"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("PASS"), std::string::npos);
  const auto j = nlohmann::json::parse(testing::Slurp(dir_ + "/report.json"));
  EXPECT_TRUE(j["verify"]["passed"].get<bool>());
  EXPECT_EQ(j["verify"]["inferences"].get<int>(), 200);

  // A checkpoint of another shape: one error naming both sides, exit 1.
  const auto ddpg = RunTool(kSddpgc,
                            "verify " + dir_ + "/net.lnet --checkpoint " +
                                ReferencePath("ddpg.pt") + " --states " + states,
                            dir_);
  EXPECT_EQ(ddpg.exit_code, 1);
  EXPECT_NE(ddpg.err.find("program has 24 inputs, the checkpoint 22"), std::string::npos)
      << ddpg.err;
  // States of the wrong width.
  {
    std::ofstream narrow(dir_ + "/narrow.csv");
    narrow << "p0,p1\n0.5,0.5\n";
  }
  const auto bad = RunTool(kSddpgc,
                           "verify " + dir_ + "/net.lnet --checkpoint " + checkpoint_ +
                               " --states " + dir_ + "/narrow.csv",
                           dir_);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("narrow.csv"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace sddpg::runtime
