#include "sddpg/fidelity/float_reference.h"

#include <gtest/gtest.h>

namespace sddpg::runtime {
namespace {

ir::SanLayer Layer(int inputs, int outputs, std::vector<float> weights, std::vector<float> bias) {
  ir::SanLayer layer;
  layer.dense = {"", inputs, outputs, std::move(weights), std::move(bias)};
  return layer;
}

// One input, one neuron, w = 0.3, b = 0.1, input spiking at every step.
// By hand (V_th 0.5, d_c 0.5, d_v 0.75):
//   t1: c = 0.4,  v = 0.4                  -> 0
//   t2: c = 0.6,  v = 0.75 * 0.4 + 0.6 = 0.9 -> 1
//   t3: c = 0.7,  v = 0 (reset) + 0.7       -> 1
//   t4: c = 0.75, v = 0.75                  -> 1
TEST(FloatReferenceTest, SingleNeuronHandWorked) {
  ir::SanModel model;
  model.num_inputs = 1;
  model.timesteps = 4;
  model.layers = {Layer(1, 1, {0.3f}, {0.1f})};
  auto executor = fidelity::FloatReferenceExecutor::Create(model);
  ASSERT_TRUE(executor.ok()) << executor.status().ToString();
  fidelity::FloatInference result;
  const std::vector<std::uint8_t> spikes = {1, 1, 1, 1};
  ASSERT_TRUE(executor->Run(spikes, 4, &result).ok());
  EXPECT_EQ(result.output_counts()[0], 3);
  ASSERT_TRUE(executor->Run(std::span(spikes).first(1), 1, &result).ok());
  EXPECT_EQ(result.output_counts()[0], 0);
  ASSERT_TRUE(executor->Run(std::span(spikes).first(2), 2, &result).ok());
  EXPECT_EQ(result.output_counts()[0], 1);
}

// Subtractive reset in snnTorch's form, v(t) = d_v v(t-1) + c(t) - V_th o(t-1),
// against reset to zero, on a bias-driven neuron (d_c = 0, d_v = 1, V_th = 1,
// b = 0.75, no input spike; every value exact in binary):
//   subtract: v = .75, 1.5*, 1.25*, 1.0, 1.75*, 1.5*, 1.25*, 1.0 -> 5 spikes
//   zero:     v = .75, 1.5*, .75,  1.5*, .75,  1.5*, .75,  1.5* -> 4 spikes
// (1.0 does not fire: the threshold is strict). Then d_v = 0.5, b = 1: the
// threshold comes off undecayed, so after the spike at t2 (v = 1.5)
// v(t3) = 0.75 + 1 - 1 = 0.75 and no spike; subtracting d_v (v - V_th) would
// give 1.25 and fire.
TEST(FloatReferenceTest, SubtractiveResetByHand) {
  ir::SanModel model;
  model.num_inputs = 1;
  model.timesteps = 8;
  model.layers = {Layer(1, 1, {0.0f}, {0.75f})};
  model.layers[0].neuron = {1.0f, 0.0f, 1.0f, true};
  const std::vector<std::uint8_t> silent(8, 0);
  fidelity::FloatInference result;
  {
    auto executor = fidelity::FloatReferenceExecutor::Create(model);
    ASSERT_TRUE(executor.ok()) << executor.status().ToString();
    ASSERT_TRUE(executor->Run(silent, 8, &result).ok());
    EXPECT_EQ(result.output_trace, (std::vector<std::uint8_t>{0, 1, 1, 0, 1, 1, 1, 0}));
    EXPECT_EQ(result.output_counts()[0], 5);
  }
  model.layers[0].neuron.reset_subtracts = false;
  {
    auto executor = fidelity::FloatReferenceExecutor::Create(model);
    ASSERT_TRUE(executor.ok()) << executor.status().ToString();
    ASSERT_TRUE(executor->Run(silent, 8, &result).ok());
    EXPECT_EQ(result.output_trace, (std::vector<std::uint8_t>{0, 1, 0, 1, 0, 1, 0, 1}));
  }
  model.layers[0].neuron = {1.0f, 0.0f, 0.5f, true};
  model.layers[0].dense.bias = {1.0f};
  {
    auto executor = fidelity::FloatReferenceExecutor::Create(model);
    ASSERT_TRUE(executor.ok()) << executor.status().ToString();
    ASSERT_TRUE(executor->Run(std::span(silent).first(4), 4, &result).ok());
    // v = 1.0, 1.5*, 0.75, 1.375*
    EXPECT_EQ(result.output_trace, (std::vector<std::uint8_t>{0, 1, 0, 1}));
  }
}

// A second layer (w = 1, b = 0) sees layer 0's spike in the same step: spikes
// at t2, t3, t4 in layer 0 give c = 1, 1.5, 1.75 and three spikes, where a
// one-step synaptic delay would give only two.
TEST(FloatReferenceTest, LayersPropagateWithinOneTimestep) {
  ir::SanModel model;
  model.num_inputs = 1;
  model.timesteps = 4;
  model.layers = {Layer(1, 1, {0.3f}, {0.1f}), Layer(1, 1, {1.0f}, {0.0f})};
  auto executor = fidelity::FloatReferenceExecutor::Create(model);
  ASSERT_TRUE(executor.ok());
  fidelity::FloatInference result;
  ASSERT_TRUE(executor->Run(std::vector<std::uint8_t>{1, 1, 1, 1}, 4, &result).ok());
  EXPECT_EQ(result.neuron_spike_counts[0][0], 3);
  EXPECT_EQ(result.output_counts()[0], 3);
}

// v == V_th does not spike: w = 0.5 and one input spike at t1 gives v = 0.5
// exactly at t1 (no spike), then c = 0.25, v = 0.375 + 0.25 = 0.625 at t2.
TEST(FloatReferenceTest, ThresholdIsStrict) {
  ir::SanModel model;
  model.num_inputs = 1;
  model.timesteps = 2;
  model.layers = {Layer(1, 1, {0.5f}, {0.0f})};
  auto executor = fidelity::FloatReferenceExecutor::Create(model);
  ASSERT_TRUE(executor.ok());
  fidelity::FloatInference result;
  ASSERT_TRUE(executor->Run(std::vector<std::uint8_t>{1}, 1, &result).ok());
  EXPECT_EQ(result.output_counts()[0], 0);
  ASSERT_TRUE(executor->Run(std::vector<std::uint8_t>{1, 0}, 2, &result).ok());
  EXPECT_EQ(result.output_counts()[0], 1);
}

TEST(FloatReferenceTest, StateStartsAtZeroForEveryInference) {
  ir::SanModel model;
  model.num_inputs = 1;
  model.layers = {Layer(1, 1, {0.3f}, {0.1f})};
  auto executor = fidelity::FloatReferenceExecutor::Create(model);
  ASSERT_TRUE(executor.ok());
  fidelity::FloatInference first, second;
  const std::vector<std::uint8_t> spikes = {1, 1, 1, 1};
  ASSERT_TRUE(executor->Run(spikes, 4, &first).ok());
  ASSERT_TRUE(executor->Run(spikes, 4, &second).ok());
  EXPECT_EQ(first.neuron_spike_counts, second.neuron_spike_counts);
}

TEST(FloatReferenceTest, BadInputsAreErrors) {
  ir::SanModel model;
  model.num_inputs = 2;
  model.layers = {Layer(2, 1, {0.3f, 0.3f}, {0.1f})};
  auto executor = fidelity::FloatReferenceExecutor::Create(model);
  ASSERT_TRUE(executor.ok());
  fidelity::FloatInference result;
  EXPECT_EQ(executor->Run(std::vector<std::uint8_t>{1, 0, 1}, 2, &result).code(),
            StatusCode::kInvalidArgument);
  const Status s = executor->Run(std::vector<std::uint8_t>{1, 2}, 1, &result);
  EXPECT_NE(s.message().find("step 1, input 1 is 2"), std::string::npos) << s.message();
  model.layers[0].dense.bias.clear();
  EXPECT_FALSE(fidelity::FloatReferenceExecutor::Create(model).ok());
}

}  // namespace
}  // namespace sddpg::runtime
