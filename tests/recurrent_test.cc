// Recurrent layers (SanLayer::recurrent, issue 9): the float reference's
// recurrent term against a hand-worked case, the compiled schedule, and the
// emulated chip (runtime::Engine driven by x86_host::EpochPlan) against the
// float reference and the integer reference of the same quantized network.
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/x86_host/epoch.h"
#include "status_matchers.h"

namespace sddpg {
namespace {

using ir::DenseLayer;
using ir::SanLayer;
using ir::SanModel;

// 2 inputs -> 2 recurrent neurons -> 2 outputs; neuron 1 of layer 0 hears
// neuron 0's spike of the previous step with weight 0.4.
ir::SanModel HandModel(bool recurrent = true) {
  ir::SanModel m;
  m.num_inputs = 2;
  m.timesteps = 3;
  ir::SanLayer l0;
  l0.dense = {"rec", 2, 2, {0.9f, 0.0f, 0.0f, 0.4f}, {0.0f, 0.0f}};
  if (recurrent) l0.recurrent = ir::DenseLayer{"rec.w_rec", 2, 2, {0.0f, 0.0f, 0.4f, 0.0f}, {}};
  ir::SanLayer l1;
  l1.dense = {"out", 2, 2, {0.9f, 0.0f, 0.0f, 0.9f}, {0.0f, 0.0f}};
  m.layers = {l0, l1};
  return m;
}

// Step 1: input 0; step 2: input 1; step 3: nothing.
const std::vector<std::uint8_t> kHandSpikes = {1, 0, 0, 1, 0, 0};

// Worked by hand with d_c = 1/2, d_v = 3/4, V_th = 1/2 (strict >):
//   t=1  n0: c = 0.9, v = 0.9 -> spike       n1: c = 0, v = 0
//   t=2  n0: c = 0.45, v = 0 + 0.45 (reset)   n1: c = 0.4 (input 1)
//                                                  + 0.4 (n0 at t=1) = 0.8 -> spike
//   t=3  n0: c = 0.225, v = 0.75*0.45 + 0.225 = 0.5625 -> spike
//        n1: c = 0.4, v = 0 + 0.4 (reset)
// so layer 0 spikes (2, 1); without the recurrent term n1 never reaches
// 0.5 (c = 0.4, then 0.2 + 0.3 = 0.5, not > 0.5). Layer 1 (0.9 per spike):
//   out0: t=1 spike, t=2 c = 0.45 no, t=3 c = 0.225 + 0.9 -> spike (2)
//   out1: t=2 spike, t=3 c = 0.45, v = 0.45 no (1).
TEST(RecurrentFloatTest, HandWorkedRecurrentTerm) {
  auto exec = fidelity::FloatReferenceExecutor::Create(HandModel());
  ASSERT_TRUE(exec.ok()) << exec.status().ToString();
  fidelity::FloatInference out;
  ASSERT_OK(exec->Run(kHandSpikes, 3, &out));
  EXPECT_EQ(out.neuron_spike_counts[0], (std::vector<int>{2, 1}));
  EXPECT_EQ(out.neuron_spike_counts[1], (std::vector<int>{2, 1}));
  auto plain = fidelity::FloatReferenceExecutor::Create(HandModel(false));
  ASSERT_TRUE(plain.ok());
  ASSERT_OK(plain->Run(kHandSpikes, 3, &out));
  EXPECT_EQ(out.neuron_spike_counts[0], (std::vector<int>{2, 0}));
}

TEST(RecurrentModelTest, ValidateChecksTheRecurrentMatrix) {
  ir::SanModel m = HandModel();
  m.layers[0].recurrent->weights.pop_back();
  EXPECT_STATUS(m.Validate(), StatusCode::kInvalidArgument,
                "layer 0: recurrent weights hold 3 values, expected 2 x 2");
  m = HandModel();
  m.layers[0].recurrent->bias = {1.0f, 1.0f};
  EXPECT_STATUS(m.Validate(), StatusCode::kInvalidArgument, "recurrent weights carry a bias");
  m = HandModel();
  m.layers[1].recurrent = ir::DenseLayer{"x", 3, 2, std::vector<float>(6, 0.0f), {}};
  EXPECT_STATUS(m.Validate(), StatusCode::kInvalidArgument,
                "layer 1: recurrent weights have shape (2, 3), expected (2, 2)");
}

TEST(RecurrentCompileTest, ScaleCoversRecurrentWeightsAndResetsCoverTheStraySpike) {
  ir::SanModel m = HandModel();
  m.layers[0].recurrent->weights[2] = 1.2f;  // the largest weight of layer 0
  m.layers[0].neuron.threshold = 1.3f;       // keeps 1.2 below V_th
  auto layers = compiler::Quantize(m, {});
  ASSERT_TRUE(layers.ok()) << layers.status().ToString();
  EXPECT_DOUBLE_EQ((*layers)[0].report.scale, 255.0 / 1.2f);
  EXPECT_EQ((*layers)[0].recurrent_weights, (std::vector<std::int32_t>{0, 0, 255, 0}));
  EXPECT_TRUE((*layers)[1].recurrent_weights.empty());
  // Recurrent last layer too: T = 3, 2 layers, epoch 3 + 3 = 6 steps.
  m.layers[1].recurrent = ir::DenseLayer{"out.w_rec", 2, 2, {0.0f, -0.5f, 0.25f, 0.0f}, {}};
  compiler::CompileOptions options;
  options.timesteps = 3;
  auto compiled = compiler::Compile(m, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  const auto& schedule = *compiled->program.schedule;
  EXPECT_EQ(schedule.epoch_length, 6u);
  std::vector<std::uint32_t> steps;
  for (const auto& r : schedule.resets) steps.push_back(r->step);
  // Layer k after its last step k+T+2 and after k+T+3, where the stray spike
  // arrives; layer 1's second reset wraps to step 1 of the next epoch.
  EXPECT_EQ(steps, (std::vector<std::uint32_t>{1, 5, 6, 6}));
}

TEST(RecurrentCompileTest, RefusesRecurrenceThatCouldFireAfterTheReset) {
  ir::SanModel m = HandModel();
  m.layers[0].recurrent->weights = {0.0f, 0.0f, 0.6f, 0.3f};  // 0.9 > V_th 0.5
  auto compiled = compiler::Compile(m, {});
  EXPECT_STATUS(compiled.status(), StatusCode::kUnimplemented,
                "rec neuron 1: its recurrent weights add up to 255 (integer units), above its "
                "threshold mantissa 142");
}

// Runs `inferences` back to back on one engine (so the resets must clear
// every trailing spike) and returns the output counts of each.
std::vector<std::vector<int>> RunChip(const ir::Program& program,
                                      const std::vector<std::vector<std::uint8_t>>& inputs,
                                      std::vector<std::vector<std::uint64_t>>* layer_counts) {
  auto engine = runtime::Engine::Create(program);
  EXPECT_TRUE(engine.ok()) << engine.status().ToString();
  auto plan = x86_host::EpochPlan::FromProgram(program, x86_host::ResetPolicy::kStaggered);
  EXPECT_TRUE(plan.ok()) << plan.status().ToString();
  std::vector<std::vector<int>> out;
  x86_host::HostWork work;
  for (const auto& in : inputs) {
    std::vector<int> counts(program.num_outputs);
    engine->ClearLayerCounts();
    EXPECT_TRUE(plan->Run(*engine, in, counts, &work).ok());
    out.push_back(counts);
    const auto layers = engine->layer_spike_counts();
    layer_counts->emplace_back(layers.begin(), layers.end());
  }
  return out;
}

TEST(RecurrentChipTest, HandCaseOnTheEmulatedChipRepeatedly) {
  compiler::CompileOptions options;
  options.timesteps = 3;
  const ir::SanModel m = HandModel();
  auto compiled = compiler::Compile(m, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  std::vector<std::vector<std::uint64_t>> layers;
  const auto counts = RunChip(compiled->program, {kHandSpikes, kHandSpikes, kHandSpikes}, &layers);
  for (std::size_t i = 0; i < counts.size(); ++i) {
    EXPECT_EQ(counts[i], (std::vector<int>{2, 1})) << "inference " << i;
    EXPECT_EQ(layers[i], (std::vector<std::uint64_t>{3, 3})) << "inference " << i;
  }
}

// A random recurrent network whose recurrent excitation stays below V_th:
// the chip equals the integer reference of its own quantized layers on
// every inference, back to back.
TEST(RecurrentChipTest, RandomRecurrentNetworkMatchesTheIntegerReference) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> w(-0.6f, 0.8f);
  ir::SanModel m;
  m.num_inputs = 6;
  m.timesteps = 8;
  const int sizes[] = {6, 10, 8, 3};
  for (int k = 0; k < 3; ++k) {
    ir::SanLayer layer;
    layer.dense.name = "l" + std::to_string(k);
    layer.dense.inputs = sizes[k];
    layer.dense.outputs = sizes[k + 1];
    for (int i = 0; i < sizes[k] * sizes[k + 1]; ++i) layer.dense.weights.push_back(w(rng));
    for (int i = 0; i < sizes[k + 1]; ++i) layer.dense.bias.push_back(0.1f * w(rng));
    if (k != 1) {  // recurrent first and last layers
      ir::DenseLayer rec{"rec", sizes[k + 1], sizes[k + 1], {}, {}};
      const float budget = 0.45f / static_cast<float>(sizes[k + 1]);
      for (int i = 0; i < sizes[k + 1] * sizes[k + 1]; ++i) {
        rec.weights.push_back(w(rng) > 0 ? budget : -2 * budget);
      }
      layer.recurrent = rec;
    }
    m.layers.push_back(layer);
  }
  compiler::CompileOptions options;
  options.timesteps = m.timesteps;
  auto compiled = compiler::Compile(m, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  auto quantized = compiler::Quantize(m, options);
  ASSERT_TRUE(quantized.ok());
  auto reference = fidelity::QuantizedReferenceExecutor::Create(m, *quantized);
  ASSERT_TRUE(reference.ok()) << reference.status().ToString();
  std::bernoulli_distribution fire(0.5);
  std::vector<std::vector<std::uint8_t>> inputs(20);
  for (auto& in : inputs) {
    for (int i = 0; i < m.timesteps * m.num_inputs; ++i) in.push_back(fire(rng) ? 1 : 0);
  }
  std::vector<std::vector<std::uint64_t>> layers;
  const auto chip = RunChip(compiled->program, inputs, &layers);
  int active = 0;
  for (std::size_t n = 0; n < inputs.size(); ++n) {
    fidelity::QuantizedInference expected;
    ASSERT_OK(reference->Run(inputs[n], m.timesteps, &expected));
    const auto out = expected.output_counts();
    EXPECT_EQ(chip[n], std::vector<int>(out.begin(), out.end())) << "inference " << n;
    for (std::size_t k = 0; k < 3; ++k) {
      std::uint64_t total = 0;
      for (int c : expected.neuron_spike_counts[k]) total += static_cast<std::uint64_t>(c);
      EXPECT_EQ(layers[n][k], total) << "inference " << n << " layer " << k;
      active += total > 0 ? 1 : 0;
    }
  }
  EXPECT_GT(active, 30);  // the network is not silent
}

TEST(RecurrentDequantizeTest, DequantizedModelKeepsTheRecurrentIntegers) {
  const ir::SanModel m = HandModel();
  auto layers = compiler::Quantize(m, {});
  ASSERT_TRUE(layers.ok());
  auto dq = fidelity::DequantizeModel(m, *layers);
  ASSERT_TRUE(dq.ok()) << dq.status().ToString();
  ASSERT_TRUE(dq->layers[0].recurrent.has_value());
  const double scale = (*layers)[0].report.scale;  // 255 / 0.9
  EXPECT_FLOAT_EQ(dq->layers[0].recurrent->weights[2], static_cast<float>(113 / scale));
  // The dequantized float model gives the hand-worked counts as well.
  auto exec = fidelity::FloatReferenceExecutor::Create(*dq);
  ASSERT_TRUE(exec.ok());
  fidelity::FloatInference out;
  ASSERT_OK(exec->Run(kHandSpikes, 3, &out));
  EXPECT_EQ(out.neuron_spike_counts[0], (std::vector<int>{2, 1}));
  EXPECT_EQ(out.neuron_spike_counts[1], (std::vector<int>{2, 1}));
}

}  // namespace
}  // namespace sddpg
