// DNN-to-SNN conversion (issue 10) on a network small enough to work by hand,
// and `sddpgc convert` on the reference's ddpg_poisson.pt.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sddpg/converter/convert.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/formats/lnet.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg::converter {
namespace {

ir::AnnLayer Dense(std::string name, int inputs, int outputs, std::vector<float> w,
                   std::vector<float> b, ir::Activation activation) {
  ir::AnnLayer l;
  l.dense.name = std::move(name);
  l.dense.inputs = inputs;
  l.dense.outputs = outputs;
  l.dense.weights = std::move(w);
  l.dense.bias = std::move(b);
  l.activation = activation;
  return l;
}

// 2 rate inputs -> 2 ReLU -> 1 sigmoid.
//   hidden: a0 = relu(0.6 x0 + 0.2 x1), a1 = relu(0.2 x0 - 0.5 x1)
//   output: z = 2 a0 - 1 a1 + 0.4
ir::AnnModel TinyAnn() {
  ir::AnnModel m;
  m.num_inputs = 2;
  m.layers.push_back(
      Dense("fc1", 2, 2, {0.6f, 0.2f, 0.2f, -0.5f}, {0.0f, 0.0f}, ir::Activation::kRelu));
  m.layers.push_back(Dense("fc2", 2, 1, {2.0f, -1.0f}, {0.4f}, ir::Activation::kSigmoid));
  return m;
}

ir::StatesTrace States(std::vector<float> rows) {
  ir::StatesTrace s;
  s.num_inputs = 2;
  s.probabilities = std::move(rows);
  return s;
}

// One state x = (1, 0): a = (0.6, 0.2), so lambda = 0.6 and the normalised
// activations are 1 and 1/3. W'1 = W1 / 0.6; the output folds the hard
// sigmoid: W'2 = W2 * 0.6 / 4 = (0.3, -0.15), b'2 = 0.4 / 4 + 1/2 = 0.6.
// z = 1.2 - 0.2 + 0.4 = 1.4: sigmoid 0.80218, hard sigmoid 0.85.
TEST(ConvertTest, NormalisationAndSigmoidFoldByHand) {
  ConvertOptions options;
  options.threshold_grid = {0.9};
  options.output_threshold_grid = {0.5};
  auto r = ConvertAnnToSan(TinyAnn(), States({1.0f, 0.0f}), options);
  ASSERT_OK(r.status());
  const ir::SanModel& san = r->model;
  ASSERT_EQ(san.layers.size(), 2u);
  EXPECT_DOUBLE_EQ(r->report.layer_scales[0], 0.6000000238418579);  // float 0.6
  EXPECT_FLOAT_EQ(san.layers[0].dense.weights[0], 1.0f);
  EXPECT_FLOAT_EQ(san.layers[0].dense.weights[1], 0.2f / 0.6f);
  EXPECT_FLOAT_EQ(san.layers[0].dense.weights[3], -0.5f / 0.6f);
  EXPECT_FLOAT_EQ(san.layers[1].dense.weights[0], 0.3f);
  EXPECT_FLOAT_EQ(san.layers[1].dense.weights[1], -0.15f);
  EXPECT_FLOAT_EQ(san.layers[1].dense.bias[0], 0.6f);
  EXPECT_FLOAT_EQ(san.layers[0].neuron.threshold, 0.9f);
  EXPECT_FLOAT_EQ(san.layers[1].neuron.threshold, 0.5f);
  EXPECT_EQ(san.layers[0].neuron.current_decay, 0.0f);
  EXPECT_EQ(san.layers[0].neuron.voltage_decay, 1.0f);
  EXPECT_NEAR(r->report.sigmoid_fold_error, 0.85 - 1.0 / (1.0 + std::exp(-1.4)), 1e-6);
  EXPECT_EQ(r->report.grid.size(), 1u);
}

// The hidden neurons get a constant drive of 1 and 1/3 per step (input 0
// always spikes, input 1 never). With threshold 0.9 and reset to zero:
// neuron 0 crosses every step (rate 1 = its activation); neuron 1 needs 3
// steps (1/3 + 1/3 + 1/3 = 1 > 0.9), so it spikes at t = 3, 6, 9, ...:
// floor(T / 3) spikes, a rate of 1/5, 8/25, 33/100 for T = 5, 25, 100,
// approaching its activation 1/3 (errors 0.133, 0.0133, 0.0033).
TEST(ConvertTest, RatesApproachTheActivationsAsTGrows) {
  double previous_error = 1;
  for (const int t : {5, 25, 100}) {
    ConvertOptions options;
    options.timesteps = t;
    options.threshold_grid = {0.9};
    options.output_threshold_grid = {0.5};
    auto r = ConvertAnnToSan(TinyAnn(), States({1.0f, 0.0f}), options);
    ASSERT_OK(r.status());
    auto run = fidelity::FloatReferenceExecutor::Create(r->model);
    ASSERT_OK(run.status());
    std::vector<std::uint8_t> spikes;
    for (int s = 0; s < t; ++s) spikes.insert(spikes.end(), {1, 0});
    fidelity::FloatInference out;
    ASSERT_OK(run->Run(spikes, t, &out));
    EXPECT_EQ(out.neuron_spike_counts[0][0], t);
    EXPECT_EQ(out.neuron_spike_counts[0][1], t / 3);
    const double error = std::abs(out.neuron_spike_counts[0][1] / static_cast<double>(t) - 1.0 / 3);
    EXPECT_LT(error, previous_error);
    previous_error = error;
  }
  EXPECT_LT(previous_error, 0.004);
}

// Four states give the hidden activations 0.6, 0.2 | 0.3, 0.1 | 0.2, 0 |
// 0, 0 (x = (1,0), (0.5,0), (0,1), (0,0)); sorted
// 0 0 0 0.1 0.2 0.2 0.3 0.6. Nearest rank: the 50th percentile is the 4th
// value (0.1), the 75th the 6th (0.2), the maximum 0.6.
TEST(ConvertTest, PercentileNormalisation) {
  const ir::StatesTrace states = States({1, 0, 0.5f, 0, 0, 1, 0, 0});
  ConvertOptions options;
  options.threshold_grid = {1.0};
  options.output_threshold_grid = {1.0};
  auto max = ConvertAnnToSan(TinyAnn(), states, options);
  ASSERT_OK(max.status());
  EXPECT_FLOAT_EQ(static_cast<float>(max->report.layer_scales[0]), 0.6f);
  options.normalization = Normalization::kPercentile;
  options.percentile = 50;
  auto p50 = ConvertAnnToSan(TinyAnn(), states, options);
  ASSERT_OK(p50.status());
  EXPECT_FLOAT_EQ(static_cast<float>(p50->report.layer_scales[0]), 0.1f);
  options.percentile = 75;
  auto p75 = ConvertAnnToSan(TinyAnn(), states, options);
  ASSERT_OK(p75.status());
  EXPECT_FLOAT_EQ(static_cast<float>(p75->report.layer_scales[0]), 0.2f);
  EXPECT_EQ(p75->report.normalization, "75.0th percentile");
}

TEST(ConvertTest, TheGridPicksTheSmallestActionError) {
  ConvertOptions options;
  options.timesteps = 10;
  options.threshold_grid = {0.5, 0.9, 1.5};
  options.output_threshold_grid = {0.2, 0.8};
  auto r = ConvertAnnToSan(TinyAnn(), States({1, 0, 0.5f, 0, 0, 1}), options);
  ASSERT_OK(r.status());
  ASSERT_EQ(r->report.grid.size(), 6u);
  double best = 1e9;
  for (const GridPoint& g : r->report.grid) best = std::min(best, g.mean_action_error);
  EXPECT_DOUBLE_EQ(r->report.mean_action_error, best);
  EXPECT_FLOAT_EQ(r->model.layers[0].neuron.threshold,
                  static_cast<float>(r->report.chosen_threshold));
  EXPECT_FLOAT_EQ(r->model.layers[1].neuron.threshold,
                  static_cast<float>(r->report.chosen_output_threshold));
}

// Two outputs (left, right): the default objective is the steering error, and
// the chosen thresholds are the grid point where it is smallest; the action
// objective picks by the mean action error instead.
TEST(ConvertTest, SteeringObjectiveChoosesItsOwnMinimum) {
  ir::AnnModel two = TinyAnn();
  two.layers[1] =
      Dense("fc2", 2, 2, {2.0f, -1.0f, -1.0f, 3.0f}, {0.4f, -0.2f}, ir::Activation::kSigmoid);
  const ir::StatesTrace states = States({1, 0, 0.5f, 0, 0, 1, 0.3f, 0.7f, 0.9f, 0.2f});
  for (const Objective objective : {Objective::kSteering, Objective::kActionError}) {
    ConvertOptions options;
    options.timesteps = 10;
    options.objective = objective;
    options.threshold_grid = {0.4, 0.8, 1.6};
    options.output_threshold_grid = {0.1, 0.5, 0.9};
    auto r = ConvertAnnToSan(two, states, options);
    ASSERT_OK(r.status());
    ASSERT_EQ(r->report.grid.size(), 9u);
    const GridPoint* best = &r->report.grid[0];
    for (const GridPoint& g : r->report.grid) {
      const double a = objective == Objective::kSteering ? g.steering_error : g.mean_action_error;
      const double b =
          objective == Objective::kSteering ? best->steering_error : best->mean_action_error;
      if (a < b) best = &g;
    }
    EXPECT_EQ(r->report.chosen_threshold, best->threshold);
    EXPECT_EQ(r->report.chosen_output_threshold, best->output_threshold);
    EXPECT_EQ(r->report.steering_error, best->steering_error);
    EXPECT_EQ(r->report.objective,
              objective == Objective::kSteering ? "steering + speed / 4" : "mean action error");
  }
}

TEST(ConvertTest, RefusesWhatItCannotConvert) {
  ir::AnnModel tanh = TinyAnn();
  tanh.layers[0].activation = ir::Activation::kTanh;
  EXPECT_STATUS(ConvertAnnToSan(tanh, States({1, 0}), {}).status(), StatusCode::kInvalidArgument,
                "conversion needs ReLU hidden layers");
  ir::AnnModel relu_out = TinyAnn();
  relu_out.layers[1].activation = ir::Activation::kRelu;
  EXPECT_STATUS(ConvertAnnToSan(relu_out, States({1, 0}), {}).status(),
                StatusCode::kInvalidArgument, "maps a sigmoid output");
  ir::StatesTrace wide;
  wide.num_inputs = 3;
  wide.probabilities = {0, 0, 0};
  EXPECT_STATUS(ConvertAnnToSan(TinyAnn(), wide, {}).status(), StatusCode::kInvalidArgument,
                "calibration states have 3 columns, the ANN 2 inputs");
  EXPECT_STATUS(ConvertAnnToSan(TinyAnn(), States({1.5f, 0}), {}).status(),
                StatusCode::kInvalidArgument, "row 0, input 0 is 1.5");
  EXPECT_STATUS(ConvertAnnToSan(TinyAnn(), States({0, 0}), {}).status(),
                StatusCode::kInvalidArgument, "fc1 never activates");
}

TEST(SddpgcConvertTest, ConvertsTheReferencePoissonActor) {
  const std::string pt = testing::ReferencePath("ddpg_poisson.pt");
  SDDPG_REQUIRE_REFERENCE(pt);
  const std::string dir = testing::TestTempDir();
  // Robot-like rate inputs: goal ahead-left, some obstacles.
  {
    std::ofstream states(dir + "/states.csv");
    states << "p0";
    for (int i = 1; i < 24; ++i) states << ",p" << i;
    states << "\n";
    for (int n = 0; n < 40; ++n) {
      states << (n % 5) / 10.0 << "," << 0 << "," << 0.1 + 0.02 * n << "," << 0.5;
      for (int i = 4; i < 24; ++i) states << "," << ((n + i) % 7) / 10.0;
      states << "\n";
    }
  }
  const auto r = testing::RunTool(SDDPGC_PATH,
                                  "convert " + pt + " --states " + dir +
                                      "/states.csv --timesteps 10 --thresholds 0.8,1.0 "
                                      "--output-thresholds 0.4,0.6 -o " +
                                      dir + "/conv.lnet --report " + dir + "/report.json",
                                  dir);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("chosen (*)"), std::string::npos) << r.out;
  const auto program = formats::ReadProgramFile(dir + "/conv.lnet");
  ASSERT_OK(program.status());
  EXPECT_EQ(program->schedule->timesteps, 10u);
  EXPECT_EQ(program->layers[0]->decay_u, 4095);  // d_c = 0: the current is cleared every step
  EXPECT_EQ(program->layers[0]->decay_v, 0);     // d_v = 1: no leak
  const auto j = nlohmann::json::parse(testing::Slurp(dir + "/report.json"));
  EXPECT_EQ(j["conversion"]["threshold_grid"].size(), 4u);
  EXPECT_EQ(j["conversion"]["calibration_states"].get<int>(), 40);
  EXPECT_EQ(j["conversion"]["objective"], "steering + speed / 4");

  // A spiking checkpoint is refused; nothing is written.
  SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_weights.p"));
  const auto sdp = testing::RunTool(SDDPGC_PATH,
                                    "convert " + testing::ReferencePath("sddpg_bw_5_weights.p") +
                                        " --states " + dir + "/states.csv -o " + dir + "/x.lnet",
                                    dir);
  EXPECT_EQ(sdp.exit_code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.lnet"));
}

}  // namespace
}  // namespace sddpg::converter
