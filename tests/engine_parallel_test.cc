// The engine on several threads: the core partition (hand-worked shares) and
// runs whose spikes, outputs, layer counts and per-core counters must equal
// the single-thread run's step by step (the single-thread engine is held to
// a naive reference bit for bit in engine_test). No allocation per step.
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "sddpg/runtime/distributed_context.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/partition.h"
#include "sddpg/runtime/synthetic_program.h"

namespace sddpg::runtime {
namespace {

TEST(PartitionTest, EqualCostsSplitEvenlyAndSharesAreContiguous) {
  const std::vector<std::uint64_t> cost = {1, 1, 1, 1, 1, 1};
  const std::vector<int> chip = {0, 0, 0, 0, 0, 0};
  const CorePartition p = PartitionCores(cost, chip, 1, 3);
  EXPECT_EQ(p.core_begin, (std::vector<std::uint32_t>{0, 2, 4, 6}));
  EXPECT_EQ(p.ShareOf(0), 0u);
  EXPECT_EQ(p.ShareOf(3), 1u);
  EXPECT_EQ(p.ShareOf(5), 2u);
  EXPECT_FALSE(p.whole_chips);
}

TEST(PartitionTest, RanksGetWholeChipsWhenThereAreEnough) {
  // Chip 0 holds three cores of cost 1, chip 1 one core of cost 3: by whole
  // chips the halves are {0,1,2} | {3}, not the core-level cut {0,1} | {2,3}.
  const std::vector<std::uint64_t> cost = {1, 1, 1, 3};
  const std::vector<int> chip = {0, 0, 0, 1};
  const CorePartition p = PartitionCores(cost, chip, 2, 1);
  EXPECT_TRUE(p.whole_chips);
  EXPECT_EQ(p.core_begin, (std::vector<std::uint32_t>{0, 3, 4}));
  // Two threads per rank: rank 0 splits its three cores at the half of cost
  // 3, 1.5, which lies as near the cut after core 0 (cost 1) as after core 1
  // (cost 2): ties keep the earlier cut. Rank 1's single core (cost 3) ties
  // between no core and all of it, so its first thread stays empty.
  const CorePartition q = PartitionCores(cost, chip, 2, 2);
  EXPECT_EQ(q.core_begin, (std::vector<std::uint32_t>{0, 1, 3, 3, 4}));
}

TEST(PartitionTest, HeavyCoreTakesAShareOfItsOwn) {
  const std::vector<std::uint64_t> cost = {10, 1, 1, 1, 1};
  const std::vector<int> chip = {0, 0, 0, 0, 0};
  const CorePartition p = PartitionCores(cost, chip, 2, 1);  // one chip: core-level
  EXPECT_FALSE(p.whole_chips);
  EXPECT_EQ(p.core_begin, (std::vector<std::uint32_t>{0, 1, 5}));
}

// Two chips: 24 relays, then ten layers of 200 neurons on cores of 16
// compartments (13 cores each, 131 cores in all), sparse lists, a bias that
// keeps about a tenth of the neurons firing. With 24 compartments a core
// (9 cores a layer), dense rows are padded past their core into the next.
ir::Program TwoChipProgram(std::uint32_t compartments_per_core = 16) {
  SyntheticProgramSpec spec;
  spec.layer_sizes.assign(compartments_per_core == 16 ? 10 : 15, 200);
  spec.compartments_per_core = compartments_per_core;
  spec.synapses_per_list = 8;
  spec.bias_mant = 2806;
  spec.weight_min = -30;
  spec.weight_max = 30;
  auto p = MakeSyntheticProgram(spec);
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  return std::move(*p);
}

struct Trace {
  std::vector<std::vector<std::uint32_t>> spikes;
  std::vector<std::vector<std::uint8_t>> outputs;
  std::vector<std::uint64_t> layers;
  std::vector<CoreCounters> counters;
};

Trace RunSteps(const ir::Program& program, std::uint32_t threads,
               loihi::ArithmeticMode mode = loihi::ArithmeticMode::kNengoLoihi) {
  EngineOptions o;
  o.threads = threads;
  o.arithmetic_mode = mode;
  auto e = Engine::Create(program, o);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  Trace t;
  std::uint64_t x = 99;
  for (int s = 1; s <= 60; ++s) {
    for (std::uint32_t i = 0; i < e->num_inputs(); ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      if ((x >> 62) == 0) {
        EXPECT_TRUE(e->SendInput(i).ok());
      }
    }
    e->Step();
    t.spikes.emplace_back(e->last_step_spikes().begin(), e->last_step_spikes().end());
    t.outputs.emplace_back(e->last_step_output_spikes().begin(),
                           e->last_step_output_spikes().end());
    if (s == 30) {
      const lnet::CoreT& middle = *program.cores[program.cores.size() / 2];
      EXPECT_TRUE(e->ResetCompartments(middle.id, 0, middle.num_compartments).ok());
    }
  }
  t.layers.assign(e->layer_spike_counts().begin(), e->layer_spike_counts().end());
  t.counters.assign(e->counters().begin(), e->counters().end());
  return t;
}

TEST(EngineThreadsTest, EveryThreadCountGivesTheSingleThreadRun) {
  const ir::Program program = TwoChipProgram();
  ASSERT_EQ(program.cores.size(), 131u);
  const Trace one = RunSteps(program, 1);
  std::uint64_t total_spikes = 0;
  for (const auto& s : one.spikes) total_spikes += s.size();
  ASSERT_GT(total_spikes, 1000u);  // the run does real work on both chips
  for (std::uint32_t threads : {2u, 3u, 7u}) {
    const Trace many = RunSteps(program, threads);
    ASSERT_EQ(many.spikes.size(), one.spikes.size());
    for (std::size_t s = 0; s < one.spikes.size(); ++s) {
      ASSERT_EQ(many.spikes[s], one.spikes[s]) << threads << " threads, step " << s + 1;
      ASSERT_EQ(many.outputs[s], one.outputs[s]) << threads << " threads, step " << s + 1;
    }
    EXPECT_EQ(many.layers, one.layers) << threads;
    for (std::size_t k = 0; k < one.counters.size(); ++k) {
      EXPECT_EQ(many.counters[k].value, one.counters[k].value) << threads << " threads, core " << k;
    }
  }
}

// Lava's arithmetic (its own update loop) and the sparse-op counter, on
// threads: the same spikes and counters as one thread.
TEST(EngineThreadsTest, LavaArithmeticAndSparseOpsGiveTheSingleThreadRun) {
  const ir::Program program = TwoChipProgram();
  const Trace one = RunSteps(program, 1, loihi::ArithmeticMode::kLava);
  std::uint64_t total_spikes = 0;
  for (const auto& s : one.spikes) total_spikes += s.size();
  ASSERT_GT(total_spikes, 1000u);
  std::uint64_t sparse_ops = 0;
  std::uint64_t ops = 0;
  for (const CoreCounters& c : one.counters) {
    sparse_ops += c[Counter::kSynapticOpsSparse];
    ops += c[Counter::kSynapticOps];
  }
  // 8-entry sparse lists into every neuron core: most reads are sparse.
  ASSERT_GT(sparse_ops, 0u);
  ASSERT_LE(sparse_ops, ops);
  for (std::uint32_t threads : {2u, 5u}) {
    const Trace many = RunSteps(program, threads, loihi::ArithmeticMode::kLava);
    ASSERT_EQ(many.spikes, one.spikes) << threads << " threads";
    EXPECT_EQ(many.layers, one.layers) << threads;
    for (std::size_t k = 0; k < one.counters.size(); ++k) {
      EXPECT_EQ(many.counters[k].value, one.counters[k].value) << threads << " threads, core " << k;
    }
  }
}

// Rows padded into the next core (24 compartments, rows of 32) must not let
// one thread's delivery overwrite the next core's q while another thread
// updates it. A race shows up only sometimes, so the run repeats.
TEST(EngineThreadsTest, PaddedRowsAtShareBoundariesGiveTheSingleThreadRun) {
  const ir::Program program = TwoChipProgram(24);
  const Trace one = RunSteps(program, 1);
  for (int repeat = 0; repeat < 15; ++repeat) {
    for (std::uint32_t threads : {5u, 9u}) {
      const Trace many = RunSteps(program, threads);
      ASSERT_EQ(many.spikes, one.spikes) << threads << " threads, repeat " << repeat;
      for (std::size_t k = 0; k < one.counters.size(); ++k) {
        ASSERT_EQ(many.counters[k].value, one.counters[k].value)
            << threads << " threads, core " << k;
      }
    }
  }
}

TEST(EngineThreadsTest, MoreThreadsThanCoresAndResetStateWork) {
  SyntheticProgramSpec spec;
  spec.layer_sizes = {8, 2};
  auto program = MakeSyntheticProgram(spec);  // 3 cores, 8 threads: 5 empty shares
  ASSERT_TRUE(program.ok());
  const Trace one = RunSteps(*program, 1);
  const Trace many = RunSteps(*program, 8);
  EXPECT_EQ(many.spikes, one.spikes);
  EngineOptions o;
  o.threads = 8;
  auto e = Engine::Create(*program, o);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->distribution().threads, 8u);
  EXPECT_EQ(e->distribution().cores_on_this_rank, 3u);
  ASSERT_TRUE(e->SendInput(0).ok());
  e->Step();
  e->ResetState();
  EXPECT_EQ(e->current_step(), 0u);
  e->Step();
  e->Step();
  EXPECT_TRUE(e->last_step_spikes().empty());  // the queued input went with the reset
}

// Rank `rank` of `ranks` for Engine::Create alone, which plans without a
// collective (the destructor's finish command is the only broadcast).
class CreateOnlyContext final : public DistributedContext {
 public:
  CreateOnlyContext(int rank, int ranks) : rank_(rank), ranks_(ranks) {}
  int rank() const override { return rank_; }
  int size() const override { return ranks_; }
  std::string name() const override { return "create-only"; }
  void Broadcast(std::span<std::uint32_t>) override {}
  void AllToAll(std::span<const std::uint32_t>, std::span<std::uint32_t>) override { Fail(); }
  void AllToAllV(std::span<const std::uint32_t>, std::span<const int>, std::span<const int>,
                 std::span<std::uint32_t>, std::span<const int>, std::span<const int>) override {
    Fail();
  }
  void Gather(std::span<const std::uint32_t>, std::span<std::uint32_t>, std::span<const int>,
              std::span<const int>) override {
    Fail();
  }
  void Gather64(std::span<const std::uint64_t>, std::span<std::uint64_t>, std::span<const int>,
                std::span<const int>) override {
    Fail();
  }

 private:
  static void Fail() { ADD_FAILURE() << "Engine::Create called a collective"; }
  int rank_, ranks_;
};

// With ranks, a rank keeps the sparse synapse lists (a 16-bit weight and a
// 32-bit target each), the per-axon tables (five words: synapse offset,
// group, dense row, ops, sparse ops) and the 32-byte emit records (rank 0
// keeps a 4-byte layer slot of every compartment) of its own chip only: its
// engine is smaller than the one-process engine by at least that for the
// other chip, less what the exchange adds (a few words per emitted message).
TEST(EngineRanksTest, ARankHoldsTheTablesOfItsOwnChipOnly) {
  MultiChipShape shape;
  shape.chips = 2;
  shape.neurons_per_core = 200;  // 8 targets among 200: sparse lists
  shape.synapses_per_list = 8;
  auto program = MakeSyntheticProgram(MultiChipSpec(shape));
  ASSERT_TRUE(program.ok()) << program.status().ToString();
  std::uint64_t synapses[2] = {0, 0}, axons[2] = {0, 0}, compartments[2] = {0, 0};
  std::uint64_t out_axons = 0;
  for (const auto& core : program->cores) {
    synapses[core->location->chip()] += core->synapses.size();
    axons[core->location->chip()] += core->num_input_axons;
    compartments[core->location->chip()] += core->num_compartments;
    out_axons += core->out_axons.size();
  }
  ASSERT_GT(synapses[0], 100000u);
  ASSERT_GT(synapses[1], 100000u);
  auto single = Engine::Create(*program);
  ASSERT_TRUE(single.ok()) << single.status().ToString();
  for (int rank = 0; rank < 2; ++rank) {
    SCOPED_TRACE(rank);
    EngineOptions o;
    o.context = std::make_shared<CreateOnlyContext>(rank, 2);
    auto ranked = Engine::Create(*program, o);
    ASSERT_TRUE(ranked.ok()) << ranked.status().ToString();
    EXPECT_EQ(ranked->distribution().cores_on_this_rank, 128u);  // a whole chip
    const std::uint64_t other_chip = 6 * synapses[1 - rank] + 5 * 4 * axons[1 - rank] +
                                     (rank == 0 ? 28 : 32) * compartments[1 - rank];
    // The exchange's buffers: a send and a receive word per message, twice.
    const std::uint64_t exchange = 4 * sizeof(std::uint32_t) * out_axons;
    EXPECT_LE(ranked->memory_bytes() + other_chip, single->memory_bytes() + exchange)
        << "one process " << single->memory_bytes() << " B, rank " << rank << " "
        << ranked->memory_bytes() << " B";
  }
}

TEST(EngineThreadsTest, ThreadCountIsChecked) {
  EngineOptions o;
  o.threads = 0;
  auto e = Engine::Create(TwoChipProgram(), o);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("threads"), std::string::npos);
}

TEST(EngineThreadsTest, ThreadedStepDoesNotAllocate) {
  const ir::Program program = TwoChipProgram();
  EngineOptions o;
  o.threads = 2;
  auto e = Engine::Create(program, o);
  ASSERT_TRUE(e.ok());
  e->Step();  // the team's threads are up and have met once
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  for (int s = 0; s < 200; ++s) {
    for (std::uint32_t i = 0; i < e->num_inputs(); i += 3) (void)e->SendInput(i);
    e->Step();
  }
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
}

}  // namespace
}  // namespace sddpg::runtime
