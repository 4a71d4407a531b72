// The compiler against values worked out independently: scales and
// thresholds from the checkpoint's own maxima, synapse bits by hand from the
// nengo-loihi formula, core counts from the per-core limits.
#include "sddpg/compiler/compile.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/loihi_model/chip.h"
#include "test_util.h"

namespace sddpg::compiler {
namespace {

ir::SanLayer Dense(int inputs, int outputs, std::vector<float> weights, std::vector<float> bias) {
  ir::SanLayer layer;
  layer.dense = {"", inputs, outputs, std::move(weights), std::move(bias)};
  return layer;
}

ir::SanModel Model(int inputs, std::vector<ir::SanLayer> layers) {
  ir::SanModel model;
  model.num_inputs = inputs;
  model.layers = std::move(layers);
  return model;
}

void ExpectWithinLimits(const ir::Program& program) {
  const loihi::CoreLimits& lim = loihi::kCoreLimits;
  for (const auto& core : program.cores) {
    EXPECT_LE(core->num_compartments, static_cast<std::uint32_t>(lim.compartments));
    EXPECT_LE(core->num_input_axons, static_cast<std::uint32_t>(lim.input_axons));
    EXPECT_LE(core->out_axons.size(), static_cast<std::size_t>(lim.output_axons));
    EXPECT_LE(core->synapse_bits, static_cast<std::uint64_t>(lim.synapse_bits));
  }
  EXPECT_TRUE(ir::ValidateProgram(program).ok());
}

class ReferenceCompileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
    SDDPG_REQUIRE_REFERENCE(weights);
    SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_bias.p"));
    auto model = formats::ReadSddpgCheckpoint(weights, testing::ReferencePath("sddpg_bw_5_bias.p"));
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    model_ = std::move(*model);
  }
  ir::SanModel model_;
};

TEST_F(ReferenceCompileTest, ScaleAndThresholdPerLayerFromTheCheckpointMaxima) {
  auto result = Compile(model_, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  // Layer 1 per the issue: scale 255 / 0.5470014, vthMant round(scale * 0.5) = 233.
  EXPECT_NEAR(result->report.layers[0].scale, 255.0 / 0.5470014, 1e-3);
  EXPECT_EQ(result->report.layers[0].vth_mant, 233);
  for (std::size_t k = 0; k < model_.layers.size(); ++k) {
    const auto& dense = model_.layers[k].dense;
    double m = 0;
    for (float w : dense.weights) m = std::max(m, std::fabs(double{w}));
    for (float b : dense.bias) m = std::max(m, std::fabs(double{b}));
    const double scale = 255.0 / m;
    EXPECT_NEAR(result->report.layers[k].scale, scale, 1e-9 * scale) << k;
    EXPECT_EQ(result->report.layers[k].vth_mant, std::lround(scale * 0.5)) << k;
    EXPECT_EQ(result->program.layers[k]->vth_mant, std::lround(scale * 0.5)) << k;
    EXPECT_EQ(result->report.layers[k].values_clipped, 0u);
    // d_c = 0.5 and d_v = 0.75 are exact on Loihi: dU = 2047, dV = 1024.
    EXPECT_EQ(result->report.layers[k].decay_u, 2047);
    EXPECT_EQ(result->report.layers[k].decay_v, 1024);
    EXPECT_DOUBLE_EQ(result->report.layers[k].effective_current_decay, 0.5);
    EXPECT_DOUBLE_EQ(result->report.layers[k].effective_voltage_decay, 0.75);
  }
}

TEST_F(ReferenceCompileTest, ReferencePlacementUsesNineCores) {
  CompileOptions options;
  options.placement = Placement::kReference;
  auto result = Compile(model_, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  const auto& cores = result->program.cores;
  ASSERT_EQ(cores.size(), 9u);
  const std::uint32_t compartments[] = {24, 4, 2, 128, 128, 128, 128, 128, 128};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(cores[i]->num_compartments, compartments[i]) << i;
  // SDDPG.md 6: p = id % 4, x = id / 16, y = (id - 16x) / 4 + 1 (NxSDK rows
  // from 1; ours from 0). Core 8: p 0, x 0, y 3 -> row 2.
  EXPECT_EQ(cores[5]->location->core_in_tile(), 1);
  EXPECT_EQ(cores[5]->location->tile_y(), 1);
  EXPECT_EQ(cores[8]->location->tile_x(), 0);
  EXPECT_EQ(cores[8]->location->tile_y(), 2);
  EXPECT_EQ(cores[8]->location->core_in_tile(), 0);
  ExpectWithinLimits(result->program);
}

// Synapse bits of one hidden layer when it sits whole on one core, computed
// here from the nengo-loihi formula (LOIHI.md) independently of the
// compiler: per source, an excitatory and an inhibitory list, each dense over
// its first..last target or sparse, whichever is cheaper.
std::int64_t WholeLayerBits(const ir::SanLayer& layer, double scale) {
  auto chunked = [](std::int64_t n, int entry_bits) {
    std::int64_t bits = 0;
    for (std::int64_t left = n; left > 0; left -= 64) {
      const std::int64_t raw = std::min<std::int64_t>(left, 64) * entry_bits + 10;
      bits += (raw + 63) / 64 * 64;
    }
    return bits;
  };
  auto index_bits = [](int max_index) {
    int b = 0;
    while ((1 << b) < max_index + 1) ++b;
    for (int code : {0, 6, 7, 8, 9, 10, 11, 12}) {
      if (code >= b) return code;
    }
    return 99;
  };
  const auto& d = layer.dense;
  std::int64_t total = 0;
  for (int src = 0; src <= d.inputs; ++src) {
    for (int sign : {1, -1}) {
      std::vector<int> targets;
      for (int n = 0; n < d.outputs; ++n) {
        const float w = src < d.inputs ? d.Weight(n, src) : d.bias[n];
        const long wi = std::lround(scale * w);
        if (wi * sign > 0) targets.push_back(n);
      }
      if (targets.empty()) continue;
      const int span = targets.back() - targets.front();
      total += std::min(chunked(span + 1, 8),
                        chunked(static_cast<std::int64_t>(targets.size()), 8 + index_bits(span)));
    }
  }
  return total;
}

TEST_F(ReferenceCompileTest, PackUsesTheFewestCores) {
  auto result = Compile(model_, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ExpectWithinLimits(result->program);
  // By hand: 798 compartments fit one core (1024), but the two 256 x 256
  // layers alone need more synapse memory than two cores hold, so no program
  // has fewer than 3 cores; splitting a layer over cores only adds bits.
  const std::int64_t layer1 = WholeLayerBits(model_.layers[1], result->report.layers[1].scale);
  const std::int64_t layer2 = WholeLayerBits(model_.layers[2], result->report.layers[2].scale);
  EXPECT_GT(layer1, loihi::kCoreLimits.synapse_bits);  // so neither fits a core alone...
  EXPECT_GT(layer1 + layer2, 2 * loihi::kCoreLimits.synapse_bits);  // ...nor both in two
  EXPECT_EQ(result->program.cores.size(), 3u);
}

TEST_F(ReferenceCompileTest, ScheduleAndStaggeredResets) {
  auto result = Compile(model_, {});
  ASSERT_TRUE(result.ok());
  const auto& s = *result->program.schedule;
  // Relay + 4 layers = 5 hops: epoch T + 5 = 10 (SDDPG.md 6).
  EXPECT_EQ(s.pipeline_depth, 5u);
  EXPECT_EQ(s.epoch_length, 10u);
  EXPECT_EQ(s.input_window->first(), 1u);
  EXPECT_EQ(s.input_window->last(), 5u);
  EXPECT_EQ(s.output_window->first(), 6u);
  EXPECT_EQ(s.output_window->last(), 10u);
  ASSERT_EQ(s.bias_trains.size(), 4u);
  for (std::uint32_t k = 0; k < 4; ++k) {
    EXPECT_EQ(s.bias_trains[k]->layer, k);
    EXPECT_EQ(s.bias_trains[k]->window->first(), k + 1);  // k+1..k+T
    EXPECT_EQ(s.bias_trains[k]->window->last(), k + 5);
  }
  // Layer k works at steps k+3..k+7 and is cleared at the end of k+7, on
  // every core that holds part of it.
  std::vector<std::uint32_t> reset_compartments(4, 0);
  for (const auto& r : s.resets) {
    ASSERT_GE(r->step, 7u);
    ASSERT_LE(r->step, 10u);
    reset_compartments[r->step - 7] += r->count;
  }
  EXPECT_EQ(reset_compartments, (std::vector<std::uint32_t>{256, 256, 256, 2}));
}

TEST_F(ReferenceCompileTest, ReferenceDecaysAndTruncation) {
  CompileOptions options;
  options.reference_decays = true;
  options.weight_rounding = loihi::WeightRounding::kTowardZero;
  auto result = Compile(model_, options);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->report.layers[0].decay_u, 2048);
  EXPECT_DOUBLE_EQ(result->report.layers[0].effective_current_decay, 2047.0 / 4096.0);
  // Truncation rounds more weights to zero than rounding does.
  auto rounded = Compile(model_, {});
  ASSERT_TRUE(rounded.ok());
  EXPECT_GT(result->report.layers[1].weights_rounded_to_zero,
            rounded->report.layers[1].weights_rounded_to_zero);
}

// Every neuron compartment's threshold mantissa, by layer.
std::vector<std::set<int>> NeuronThresholds(const ir::Program& program) {
  std::vector<std::set<int>> out(program.layers.size());
  for (const auto& core : program.cores) {
    for (const auto& slice : core->slices) {
      if (slice->role != lnet::SliceRole::Neuron) continue;
      for (std::uint32_t i = 0; i < slice->count; ++i) {
        const auto& profile =
            core->profiles[core->compartment_profile[slice->first_compartment + i]];
        out.at(slice->layer).insert(profile.vth_mant());
      }
    }
  }
  return out;
}

// The reference deployment (--placement reference --weight-rounding truncate
// --reference-decays) truncates the threshold mantissa as the reference code's
// int(vth * scale) did. By hand from the published checkpoint: max |W, b| per
// layer is 0.5470014, 0.4228324, 0.33303615 and 0.16360359 (float32), so
// 255 / max * 0.5 = 233.09, 301.54, 382.84 and 779.32: truncated 233, 301,
// 382, 779; rounded 233, 302, 383, 779.
TEST_F(ReferenceCompileTest, ReferenceDeploymentTruncatesThresholds) {
  CompileOptions options;
  options.placement = Placement::kReference;
  options.weight_rounding = loihi::WeightRounding::kTowardZero;
  options.reference_decays = true;
  auto truncated = Compile(model_, options);
  ASSERT_TRUE(truncated.ok()) << truncated.status().ToString();
  const std::vector<std::set<int>> want = {{233}, {301}, {382}, {779}};
  EXPECT_EQ(NeuronThresholds(truncated->program), want);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(truncated->report.layers[k].vth_mant, *want[k].begin()) << "layer " << k;
    EXPECT_EQ(truncated->program.layers[k]->vth_mant, *want[k].begin()) << "layer " << k;
  }
  options.weight_rounding = loihi::WeightRounding::kNearestEven;
  auto rounded = Compile(model_, options);
  ASSERT_TRUE(rounded.ok()) << rounded.status().ToString();
  EXPECT_EQ(NeuronThresholds(rounded->program),
            (std::vector<std::set<int>>{{233}, {302}, {383}, {779}}));
}

TEST_F(ReferenceCompileTest, PerNeuronScalingStaysWithinTheProfileBudget) {
  CompileOptions options;
  options.scaling = Scaling::kPerNeuron;
  options.threshold_profiles = 8;
  auto per_neuron = Compile(model_, options);
  ASSERT_TRUE(per_neuron.ok()) << per_neuron.status().ToString();
  auto per_layer = Compile(model_, {});
  ASSERT_TRUE(per_layer.ok());
  ExpectWithinLimits(per_neuron->program);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_LE(per_neuron->report.layers[k].distinct_thresholds, 8);
    EXPECT_EQ(per_neuron->report.layers[k].values_clipped, 0u);
    // Larger scales can only shrink the rounding error (in float units).
    EXPECT_LE(per_neuron->report.layers[k].mean_abs_error,
              per_layer->report.layers[k].mean_abs_error);
    EXPECT_EQ(per_neuron->program.layers[k]->neuron_scales.size(),
              model_.layers[k].dense.bias.size());
  }
}

// A hand-worked tiny network: 2 inputs -> 3 neurons.
//   W = [[ 0.5, -0.25],    b = [0.125, 0, -0.5]
//        [ 1.0,  0    ],
//        [-0.75, 0.25 ]]
// max |W, b| = 1 -> scale 255; vthMant round(127.5) = 128 (ties to even).
// Integer weights: [[128, -64], [255, 0], [-191, 64]] (0.75 * 255 = 191.25),
// biases [32, 0, -128].
TEST(CompileTest, TinyNetworkByHand) {
  const auto model =
      Model(2, {Dense(2, 3, {0.5f, -0.25f, 1.0f, 0.0f, -0.75f, 0.25f}, {0.125f, 0.0f, -0.5f})});
  auto result = Compile(model, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_DOUBLE_EQ(result->report.layers[0].scale, 255.0);
  EXPECT_EQ(result->report.layers[0].vth_mant, 128);
  EXPECT_EQ(result->report.layers[0].weights_rounded_to_zero, 0u);
  // Everything fits one core: 2 relays, 1 bias neuron, 3 neurons.
  ASSERT_EQ(result->program.cores.size(), 1u);
  const lnet::CoreT& core = *result->program.cores[0];
  EXPECT_EQ(core.num_compartments, 6u);
  // Input axons: 2 relay + 1 bias host axons; input 0 -> exc {0,1} + inh {2};
  // input 1 -> exc {2} + inh {0}; bias -> exc {0} + inh {2}. 3 + 6 = 9.
  EXPECT_EQ(core.num_input_axons, 9u);
  // Bits by hand (8-bit weights, chunk header 10, words of 64):
  //  host lists: 3 x (1*8 + 10 -> 64) = 192
  //  input 0 exc targets 0..1 dense: 2*8+10 = 26 -> 64; every other list has
  //  one target: 8+10 -> 64. Six lists -> 384. Total 576.
  EXPECT_EQ(core.synapse_bits, 576u);
  // The weights on the synapses of input 0's excitatory list: 128 and 255.
  std::vector<int> weights;
  for (std::uint32_t a = 0; a < core.num_input_axons; ++a) {
    for (std::uint32_t s = core.axon_synapse_offset[a]; s < core.axon_synapse_offset[a + 1]; ++s) {
      weights.push_back(core.synapses[s].weight());
    }
  }
  std::sort(weights.begin(), weights.end());
  // Relay/bias host weights 120 x 3, plus 128, -64, 255, -191, 64, 32, -128.
  EXPECT_EQ(weights, (std::vector<int>{-191, -128, -64, 32, 64, 120, 120, 120, 128, 255}));
}

TEST(CompileTest, TruncateRoundsTowardZero) {
  // 0.75 * 255 = 191.25 and 0.999 * 255 = 254.745: round gives 191 / 255,
  // truncate 191 / 254.
  const auto model = Model(1, {Dense(1, 2, {0.75f, 0.999f}, {1.0f, 0.0f})});
  CompileOptions options;
  options.weight_rounding = loihi::WeightRounding::kTowardZero;
  auto q = Quantize(model, options);
  ASSERT_TRUE(q.ok());
  EXPECT_EQ((*q)[0].weights, (std::vector<std::int32_t>{191, 254}));
  auto r = Quantize(model, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ((*r)[0].weights, (std::vector<std::int32_t>{191, 255}));
}

TEST(CompileTest, MixedSignModeUsesEvenWeights) {
  // Mixed 8-bit weights are multiples of 2 up to 254: scale 254, 0.3 * 254 =
  // 76.2 -> 76, -0.5 * 254 = -127 -> -128 or -126 (ties to even step: -127/2
  // = -63.5 -> -64 -> -128).
  const auto model = Model(1, {Dense(1, 2, {0.3f, -0.5f}, {1.0f, 0.0f})});
  CompileOptions options;
  options.sign_handling = SignHandling::kMixed;
  auto q = Quantize(model, options);
  ASSERT_TRUE(q.ok());
  EXPECT_DOUBLE_EQ((*q)[0].report.scale, 254.0);
  EXPECT_EQ((*q)[0].weights, (std::vector<std::int32_t>{76, -128}));
  auto result = Compile(model, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
}

TEST(CompileTest, FanInBeyondTheAxonLimitNamesLayerResourceNeedAndLimit) {
  // One neuron with 5000 positive inputs: 5000 excitatory lists + the bias.
  const auto model = Model(5000, {Dense(5000, 1, std::vector<float>(5000, 0.1f), {0.2f})});
  auto result = Compile(model, {});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(result.status().message().find("layer 'layer0' neuron 0 needs 5001 input axons"),
            std::string::npos)
      << result.status().message();
  EXPECT_NE(result.status().message().find("limit of 4096"), std::string::npos);
}

// 4 inputs -> 199 995 neurons, neuron n reading input n % 4 only: with the 4
// relays and 1 bias neuron that is 200 000 compartments. At most 1024 per
// core needs ceil(200000 / 1024) = 196 cores > 128, so the program spills
// onto a second chip. (A dense 24-input layer of this size cannot be placed
// at all: each relay would fan out to all ~196 cores, and 24 relays x 196
// cores x 2 sign groups exceed a core's 4096 output axons.)
TEST(CompileTest, TwoHundredThousandCompartmentsSpillOntoASecondChip) {
  constexpr int kInputs = 4;
  constexpr int kNeurons = 199995;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> uniform(0.1f, 1.0f);
  std::vector<float> weights(static_cast<std::size_t>(kNeurons) * kInputs, 0.0f), bias(kNeurons);
  for (int n = 0; n < kNeurons; ++n) {
    weights[static_cast<std::size_t>(n) * kInputs + n % kInputs] = uniform(rng);
    bias[n] = uniform(rng);
  }
  const auto model =
      Model(kInputs, {Dense(kInputs, kNeurons, std::move(weights), std::move(bias))});
  auto result = Compile(model, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->report.chips, 2);
  EXPECT_EQ(result->program.cores.size(), 196u);
  EXPECT_EQ(result->program.cores.back()->location->chip(), 1);
  std::uint64_t compartments = 0;
  for (const auto& core : result->program.cores) compartments += core->num_compartments;
  EXPECT_EQ(compartments, 200000u);
  ExpectWithinLimits(result->program);

  CompileOptions one_chip;
  one_chip.max_chips = 1;
  auto capped = Compile(model, one_chip);
  ASSERT_FALSE(capped.ok());
  EXPECT_EQ(capped.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(capped.status().message().find("more than 1 chip(s) x 128 cores"), std::string::npos)
      << capped.status().message();
}

TEST(CompileTest, ReferencePlacementRefusesALayerTooBigForACore) {
  // The output layer must fit core 2; 2000 outputs do not (1024 compartments).
  const auto model =
      Model(2, {Dense(2, 2000, std::vector<float>(4000, 0.5f), std::vector<float>(2000, 0.1f))});
  CompileOptions options;
  options.placement = Placement::kReference;
  auto result = Compile(model, options);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("does not fit one core"), std::string::npos)
      << result.status().message();
}

TEST(CompileTest, AllZeroLayerIsAnError) {
  const auto model = Model(1, {Dense(1, 1, {0.0f}, {0.0f})});
  auto result = Compile(model, {});
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("every weight and bias is zero"), std::string::npos);
}

}  // namespace
}  // namespace sddpg::compiler
