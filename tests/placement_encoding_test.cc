// `--placement spread` and `--synapse-encoding sparse|dense`: core counts and
// list layouts worked out by hand, and the property a user relies on, that
// neither option changes what the network computes.
#include <algorithm>
#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/x86_host/epoch.h"
#include "test_util.h"

namespace sddpg {
namespace {

using compiler::CompileOptions;
using compiler::Placement;
using compiler::SynapseEncodingChoice;

ir::SanModel OneLayer(int inputs, int outputs, std::vector<float> weights) {
  ir::SanModel model;
  model.num_inputs = inputs;
  ir::SanLayer layer;
  layer.dense = {"layer0", inputs, outputs, std::move(weights),
                 std::vector<float>(static_cast<std::size_t>(outputs), 0.0f)};
  model.layers = {layer};
  return model;
}

struct RunResult {
  std::vector<int> counts;
  std::vector<std::uint64_t> layer_spikes;
  std::uint64_t synaptic_ops = 0;
};

// Runs `inferences` epochs (staggered resets) of `spikes` (T x inputs per
// inference) and returns the summed output counts, layer spikes and ops.
RunResult RunProgram(const ir::Program& program, const std::vector<std::uint8_t>& spikes,
                     int inferences) {
  RunResult result;
  auto engine = runtime::Engine::Create(program);
  EXPECT_TRUE(engine.ok()) << engine.status().ToString();
  auto plan = x86_host::EpochPlan::FromProgram(program, x86_host::ResetPolicy::kStaggered);
  EXPECT_TRUE(plan.ok()) << plan.status().ToString();
  if (!engine.ok() || !plan.ok()) return result;
  const std::size_t per_inference =
      static_cast<std::size_t>(plan->timesteps()) * plan->num_inputs();
  std::vector<int> counts(plan->num_outputs());
  x86_host::HostWork work;
  for (int n = 0; n < inferences; ++n) {
    const auto status = plan->Run(
        *engine, std::span(spikes).subspan(n * per_inference, per_inference), counts, &work);
    EXPECT_TRUE(status.ok()) << status.ToString();
    result.counts.insert(result.counts.end(), counts.begin(), counts.end());
  }
  const auto layers = engine->layer_spike_counts();
  result.layer_spikes.assign(layers.begin(), layers.end());
  result.synaptic_ops = runtime::TotalCounters(engine->counters())[runtime::Counter::kSynapticOps];
  return result;
}

// The synapse lists of the layer's neurons (not the host's relay and bias
// axons, whose weight is the relay weight on relay/bias compartments): per
// axon, its encoding and its weights.
struct ListView {
  lnet::SynapseEncoding encoding;
  std::vector<int> weights;
};
std::vector<ListView> LayerLists(const lnet::CoreT& core) {
  std::map<std::uint32_t, bool> neuron_compartment;
  for (const auto& slice : core.slices) {
    for (std::uint32_t c = 0; c < slice->count; ++c) {
      neuron_compartment[slice->first_compartment + c] = slice->role == lnet::SliceRole::Neuron;
    }
  }
  std::vector<ListView> lists;
  for (std::uint32_t a = 0; a < core.num_input_axons; ++a) {
    const std::uint32_t begin = core.axon_synapse_offset[a];
    const std::uint32_t end = core.axon_synapse_offset[a + 1];
    if (begin == end || !neuron_compartment[core.synapses[begin].compartment()]) continue;
    ListView list{core.axon_format[a].encoding(), {}};
    for (std::uint32_t s = begin; s < end; ++s) list.weights.push_back(core.synapses[s].weight());
    lists.push_back(list);
  }
  return lists;
}

// 1 input -> 3 neurons, w = (0.5, 0, 0.5): scale 255 / 0.5 = 510, integer
// weights 255, 0, 255. The input's excitatory list targets neurons 0 and 2.
// Dense stores 0..2, the zero for neuron 1 included (3 entries, 3 ops per
// relay spike); sparse stores the two non-zero entries with their indices.
TEST(SynapseEncodingTest, DenseStoresTheGapSparseDoesNotAndBothComputeTheSame) {
  const auto model = OneLayer(1, 3, {0.5f, 0.0f, 0.5f});
  CompileOptions dense_options;
  dense_options.synapse_encoding = SynapseEncodingChoice::kDense;
  CompileOptions sparse_options;
  sparse_options.synapse_encoding = SynapseEncodingChoice::kSparse;
  auto dense = compiler::Compile(model, dense_options);
  auto sparse = compiler::Compile(model, sparse_options);
  ASSERT_TRUE(dense.ok()) << dense.status().ToString();
  ASSERT_TRUE(sparse.ok()) << sparse.status().ToString();
  ASSERT_EQ(dense->program.cores.size(), 1u);
  ASSERT_EQ(sparse->program.cores.size(), 1u);

  const auto dense_lists = LayerLists(*dense->program.cores[0]);
  ASSERT_EQ(dense_lists.size(), 1u);
  EXPECT_EQ(dense_lists[0].encoding, lnet::SynapseEncoding::Dense);
  EXPECT_EQ(dense_lists[0].weights, (std::vector<int>{255, 0, 255}));
  const auto sparse_lists = LayerLists(*sparse->program.cores[0]);
  ASSERT_EQ(sparse_lists.size(), 1u);
  EXPECT_EQ(sparse_lists[0].encoding, lnet::SynapseEncoding::Sparse);
  EXPECT_EQ(sparse_lists[0].weights, (std::vector<int>{255, 255}));

  // p = 1 for 5 steps: 5 relay spikes, each reading the list once, so dense
  // reads exactly 5 entries more (the zero weight); the outputs are equal.
  const std::vector<std::uint8_t> spikes(5, 1);
  const RunResult d = RunProgram(dense->program, spikes, 1);
  const RunResult s = RunProgram(sparse->program, spikes, 1);
  EXPECT_EQ(d.counts, s.counts);
  EXPECT_EQ(d.counts[1], 0);  // neuron 1 has no input
  EXPECT_GT(d.counts[0], 0);
  EXPECT_EQ(d.counts[0], d.counts[2]);
  EXPECT_EQ(d.synaptic_ops, s.synaptic_ops + 5);
}

// Auto picks the cheaper list (nengo-loihi bits, LOIHI.md): two targets 99
// apart cost 100 x 8 + 10 -> 832 bits dense but 2 x (8 + 7) + 10 -> 64
// sparse; 4 consecutive targets cost 4 x 8 + 10 -> 64 dense and
// 4 x (8 + 6) + 10 -> 128 sparse.
TEST(SynapseEncodingTest, AutoPicksTheEncodingWithFewerBits) {
  std::vector<float> far(100, 0.0f);
  far[0] = 0.5f;
  far[99] = 0.5f;
  auto sparse_wins = compiler::Compile(OneLayer(1, 100, far), {});
  ASSERT_TRUE(sparse_wins.ok()) << sparse_wins.status().ToString();
  auto lists = LayerLists(*sparse_wins->program.cores[0]);
  ASSERT_EQ(lists.size(), 1u);
  EXPECT_EQ(lists[0].encoding, lnet::SynapseEncoding::Sparse);
  EXPECT_EQ(lists[0].weights.size(), 2u);

  auto dense_wins = compiler::Compile(OneLayer(1, 4, {0.5f, 0.25f, 0.5f, 0.25f}), {});
  ASSERT_TRUE(dense_wins.ok()) << dense_wins.status().ToString();
  lists = LayerLists(*dense_wins->program.cores[0]);
  ASSERT_EQ(lists.size(), 1u);
  EXPECT_EQ(lists[0].encoding, lnet::SynapseEncoding::Dense);
  EXPECT_EQ(lists[0].weights.size(), 4u);
}

class SpreadPlacementTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
    const std::string bias = testing::ReferencePath("sddpg_bw_5_bias.p");
    SDDPG_REQUIRE_REFERENCE(weights);
    SDDPG_REQUIRE_REFERENCE(bias);
    auto model = formats::ReadSddpgCheckpoint(weights, bias);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    model_ = *std::move(model);
  }

  // Per Program.layers index, the sizes of its Neuron slices, largest first
  // (the order of the cores is the placer's business).
  static std::vector<std::vector<std::uint32_t>> LayerRuns(const ir::Program& program) {
    std::vector<std::vector<std::uint32_t>> runs(program.layers.size());
    for (const auto& core : program.cores) {
      for (const auto& slice : core->slices) {
        if (slice->role == lnet::SliceRole::Neuron) runs[slice->layer].push_back(slice->count);
      }
    }
    for (auto& r : runs) std::sort(r.rbegin(), r.rend());
    return runs;
  }

  ir::SanModel model_;
};

// Default spread: one core per 64 neurons of each layer, the relays and the
// bias neurons on cores of their own: 2 + 4 + 4 + 4 + 1 = 15 cores.
TEST_F(SpreadPlacementTest, DefaultPutsSixtyFourNeuronsOnEachCore) {
  CompileOptions options;
  options.placement = Placement::kSpread;
  auto result = compiler::Compile(model_, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->program.cores.size(), 15u);
  const auto runs = LayerRuns(result->program);
  ASSERT_EQ(runs.size(), 4u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(runs[k], (std::vector<std::uint32_t>{64, 64, 64, 64})) << "layer " << k;
  }
  EXPECT_EQ(runs[3], (std::vector<std::uint32_t>{2}));
}

// --spread-cores 16: 14 cores for the layers in proportion to their
// synapses, outputs x (inputs + bias): 256 x 25 = 6 400, 256 x 257 = 65 792
// twice, 2 x 257 = 514 (sum 138 498). 14 x share rounds to 0.65 -> 1,
// 6.65 -> 7, 7, 0.05 -> 1: 2 + 1 + 7 + 7 + 1 = 18 cores, 256 neurons over 7
// cores as 37, 37, 37, 37, 36, 36, 36.
TEST_F(SpreadPlacementTest, SpreadCoresBalanceSynapticWork) {
  CompileOptions options;
  options.placement = Placement::kSpread;
  options.spread_cores = 16;
  auto result = compiler::Compile(model_, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->program.cores.size(), 18u);
  const auto runs = LayerRuns(result->program);
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[0], (std::vector<std::uint32_t>{256}));
  const std::vector<std::uint32_t> seven = {37, 37, 37, 37, 36, 36, 36};
  EXPECT_EQ(runs[1], seven);
  EXPECT_EQ(runs[2], seven);
  EXPECT_EQ(runs[3], (std::vector<std::uint32_t>{2}));
}

// Placement moves neurons between cores, never their arithmetic: pack,
// spread and the sparse/dense encodings give the same output counts and the
// same spikes in every layer on the same input spikes.
TEST_F(SpreadPlacementTest, PlacementAndEncodingDoNotChangeTheResult) {
  constexpr int kInferences = 12;
  constexpr int kT = 5;
  std::mt19937 rng(20240611);
  std::bernoulli_distribution spike(0.3);
  std::vector<std::uint8_t> spikes(static_cast<std::size_t>(kInferences) * kT * 24);
  for (auto& s : spikes) s = spike(rng) ? 1 : 0;

  auto pack = compiler::Compile(model_, {});
  ASSERT_TRUE(pack.ok()) << pack.status().ToString();
  const RunResult expected = RunProgram(pack->program, spikes, kInferences);
  ASSERT_EQ(expected.counts.size(), 2u * kInferences);
  ASSERT_GT(expected.layer_spikes[0], 0u);

  std::vector<std::pair<const char*, CompileOptions>> variants(4);
  variants[0].first = "spread";
  variants[0].second.placement = Placement::kSpread;
  variants[1].first = "spread, 16 cores";
  variants[1].second.placement = Placement::kSpread;
  variants[1].second.spread_cores = 16;
  variants[2].first = "sparse";
  variants[2].second.synapse_encoding = SynapseEncodingChoice::kSparse;
  variants[3].first = "spread, dense";
  variants[3].second.placement = Placement::kSpread;
  variants[3].second.synapse_encoding = SynapseEncodingChoice::kDense;
  for (const auto& [label, options] : variants) {
    auto compiled = compiler::Compile(model_, options);
    ASSERT_TRUE(compiled.ok()) << label << ": " << compiled.status().ToString();
    const RunResult got = RunProgram(compiled->program, spikes, kInferences);
    EXPECT_EQ(got.counts, expected.counts) << label;
    EXPECT_EQ(got.layer_spikes, expected.layer_spikes) << label;
  }
}

}  // namespace
}  // namespace sddpg
