// The batched engine against B separate single-stream engines (which
// engine_test holds to a naive reference bit for bit): every lane's output
// spikes step by step, output and layer counts, per-core counters and
// compartment states must be identical, for several lane counts (1, a
// non-multiple of the vector width, 64, and 70 and 100 for the padded widths
// 96 and 128), both arithmetic modes, dense, sparse and refractory programs
// and every delivery kernel. Plus the lane-at-rest test the
// batched controller relies on, and no allocation per step.
#include <cstdint>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"

namespace sddpg::runtime {
namespace {

std::uint64_t Lcg(std::uint64_t& x) {
  x = x * 6364136223846793005ull + 1442695040888963407ull;
  return x >> 33;
}

enum class Shape { kSan, kSparseBiased, kPaddedCores, kRefractory };

ir::Program MakeProgram(Shape shape) {
  SyntheticProgramSpec spec;
  if (shape == Shape::kSparseBiased) {
    // Sparse lists into 3 cores a layer, a bias that makes neurons fire on
    // their own (active updates without input, padding lanes spiking).
    spec.layer_sizes = {96, 96, 4};
    spec.compartments_per_core = 40;
    spec.synapses_per_list = 7;
    spec.bias_mant = 2806;
    spec.weight_min = -40;
    spec.weight_max = 38;
  } else if (shape == Shape::kPaddedCores) {
    // Dense rows padded past their core into the next one.
    spec.layer_sizes = {50, 50, 3};
    spec.compartments_per_core = 24;
  }
  auto program = MakeSyntheticProgram(spec);
  EXPECT_TRUE(program.ok()) << program.status().ToString();
  if (shape == Shape::kRefractory) {
    // The SAN with a refractory period of R = 3 on every layer neuron (the
    // relays keep R = 1): the update path that carries the counter; and the
    // voltage floor -2^31 + 1 on every other core (relays included), whose
    // voltage sum can leave int32 (the saturating update path), so that each
    // update path runs with and without the counter.
    for (std::size_t k = 0; k < program->cores.size(); ++k) {
      for (lnet::CompartmentProfile& f : program->cores[k]->profiles) {
        f = lnet::CompartmentProfile(f.decay_u(), f.decay_v(), f.vth_mant(), f.bias_mant(),
                                     f.bias_exp(), k == 0 ? f.refract_delay() : 3,
                                     k % 2 == 0 ? loihi::kNegVmLimitMax : f.neg_vm_limit(),
                                     f.pos_vm_limit());
      }
    }
  }
  return std::move(program).value();
}

// Runs the scenario on one single-stream engine per lane and on a batch;
// compares as it goes.
void ExpectIdentical(Shape shape, std::uint32_t lanes, EngineOptions options, int steps = 30) {
  const ir::Program program = MakeProgram(shape);
  std::vector<Engine> singles;
  for (std::uint32_t b = 0; b < lanes; ++b) {
    auto e = Engine::Create(program, options);
    ASSERT_TRUE(e.ok()) << e.status().ToString();
    singles.push_back(std::move(e).value());
  }
  auto created = BatchEngine::Create(program, lanes, options);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  BatchEngine batch = std::move(created).value();
  ASSERT_EQ(batch.lanes(), lanes);
  ASSERT_EQ(batch.padded_lanes() % 16, 0u);
  const std::uint32_t inputs = batch.num_inputs();
  const auto& first_core = *program.cores.front();
  const auto& last_core = *program.cores.back();
  std::vector<std::uint64_t> rng(lanes);
  for (std::uint32_t b = 0; b < lanes; ++b) rng[b] = 1000 + 7919 * b;

  std::uint64_t total_spikes = 0;
  // Per (compartment, lane) spike counts: the batch's AddLastStepSpikes
  // against the single engines' last_step_spikes lists.
  const std::size_t compartments = batch.num_compartments();
  std::vector<std::uint32_t> batch_neuron_counts(compartments * lanes, 0);
  std::vector<std::uint32_t> single_neuron_counts(compartments * lanes, 0);
  for (int s = 1; s <= steps; ++s) {
    const int in_epoch = (s - 1) % 10 + 1;
    for (std::uint32_t b = 0; b < lanes; ++b) {
      if (in_epoch <= 5) {
        for (std::uint32_t i = 0; i < inputs; ++i) {
          if ((Lcg(rng[b]) & 1) == 0) continue;
          ASSERT_TRUE(singles[b].SendInput(i).ok());
          ASSERT_TRUE(batch.SendInput(b, i).ok());
        }
      }
      if (in_epoch == 2 && b % 3 == 1) {
        // The same axon twice in one step: delivered twice.
        for (int rep = 0; rep < 2; ++rep) {
          ASSERT_TRUE(singles[b].SendHostSpike(first_core.id, 0).ok());
          ASSERT_TRUE(batch.SendHostSpike(b, first_core.id, 0).ok());
        }
      }
    }
    for (Engine& e : singles) e.Step();
    batch.Step();
    ASSERT_EQ(batch.current_step(), static_cast<std::uint32_t>(s));
    for (std::uint32_t b = 0; b < lanes; ++b) {
      const auto want = singles[b].last_step_output_spikes();
      const auto got = batch.last_step_output_spikes(b);
      ASSERT_EQ(std::vector<std::uint8_t>(got.begin(), got.end()),
                std::vector<std::uint8_t>(want.begin(), want.end()))
          << "lane " << b << " step " << s;
      total_spikes += singles[b].last_step_spikes().size();
      for (const std::uint32_t g : singles[b].last_step_spikes()) {
        ++single_neuron_counts[g * lanes + b];
      }
    }
    batch.AddLastStepSpikes(batch_neuron_counts);
    if (in_epoch == 10) {
      for (std::uint32_t b = 0; b < lanes; ++b) {
        if (b % 2 == 0) {
          ASSERT_TRUE(singles[b].ResetCompartments(last_core.id, 0, 1).ok());
          ASSERT_TRUE(batch.ResetCompartments(b, last_core.id, 0, 1).ok());
        }
      }
      for (const auto& c : program.cores) {
        for (Engine& e : singles)
          ASSERT_TRUE(e.ResetCompartments(c->id, 0, c->num_compartments).ok());
        ASSERT_TRUE(batch.ResetCompartmentsAllLanes(c->id, 0, c->num_compartments).ok());
      }
    }
  }
  EXPECT_GT(total_spikes, 100u * lanes) << "the scenario should make the network busy";
  EXPECT_EQ(batch_neuron_counts, single_neuron_counts) << "per-compartment spike counts";

  std::vector<CoreCounters> lane_counters(batch.num_cores());
  for (std::uint32_t b = 0; b < lanes; ++b) {
    const auto oc = singles[b].output_spike_counts();
    const auto boc = batch.output_spike_counts(b);
    EXPECT_EQ(std::vector<std::uint64_t>(boc.begin(), boc.end()),
              std::vector<std::uint64_t>(oc.begin(), oc.end()))
        << "lane " << b;
    const auto lc = singles[b].layer_spike_counts();
    const auto blc = batch.layer_spike_counts(b);
    EXPECT_EQ(std::vector<std::uint64_t>(blc.begin(), blc.end()),
              std::vector<std::uint64_t>(lc.begin(), lc.end()))
        << "lane " << b;
    batch.LaneCounters(b, lane_counters);
    const auto want = singles[b].counters();
    ASSERT_EQ(want.size(), lane_counters.size());
    for (std::size_t k = 0; k < want.size(); ++k) {
      EXPECT_EQ(lane_counters[k].core_id, want[k].core_id);
      for (std::size_t c = 0; c < kNumCounters; ++c) {
        EXPECT_EQ(lane_counters[k].value[c], want[k].value[c])
            << "lane " << b << " core " << k << " counter " << kCounterInfo[c].name;
      }
    }
    for (const auto& core : program.cores) {
      for (std::uint32_t i = 0; i < core->num_compartments; ++i) {
        const auto a = singles[b].compartment_state(core->id, i);
        const auto c = batch.compartment_state(b, core->id, i);
        ASSERT_TRUE(a.ok() && c.ok());
        ASSERT_EQ(*a, *c) << "lane " << b << " core " << core->id << " compartment " << i;
      }
    }
  }
}

using Param = std::tuple<Shape, std::uint32_t, SimdPath>;
class BatchEngineIdentical : public ::testing::TestWithParam<Param> {};

TEST_P(BatchEngineIdentical, EveryLaneEqualsItsOwnEngine) {
  const auto [shape, lanes, path] = GetParam();
  EngineOptions options;
  options.simd_path = path;
  ExpectIdentical(shape, lanes, options);
}

INSTANTIATE_TEST_SUITE_P(
    LanesKernelsPrograms, BatchEngineIdentical,
    ::testing::Combine(::testing::Values(Shape::kSan, Shape::kSparseBiased, Shape::kPaddedCores,
                                         Shape::kRefractory),
                       ::testing::Values(1u, 3u, 8u, 17u, 64u, 70u, 100u),
                       ::testing::Values(SimdPath::kAuto, SimdPath::kAvx2, SimdPath::kPortable)));

TEST(BatchEngineTest, LavaArithmeticIsIdenticalToo) {
  for (const SimdPath path : {SimdPath::kAuto, SimdPath::kAvx2, SimdPath::kPortable}) {
    SCOPED_TRACE(static_cast<int>(path));
    EngineOptions options;
    options.arithmetic_mode = loihi::ArithmeticMode::kLava;
    options.simd_path = path;
    ExpectIdentical(Shape::kSan, 19, options);
    ExpectIdentical(Shape::kSparseBiased, 5, options);
  }
}

TEST(BatchEngineTest, LaneAtRestFollowsStateAndMessagesInFlight) {
  const ir::Program program = MakeProgram(Shape::kSan);
  auto created = BatchEngine::Create(program, 3);
  ASSERT_TRUE(created.ok());
  BatchEngine batch = std::move(created).value();
  for (std::uint32_t b = 0; b < 3; ++b) EXPECT_TRUE(batch.LaneAtRest(b));
  EXPECT_FALSE(batch.LaneAtRest(3));  // no such lane
  // A queued host spike is in flight in lane 1 only.
  ASSERT_TRUE(batch.SendInput(1, 0).ok());
  EXPECT_TRUE(batch.LaneAtRest(0));
  EXPECT_FALSE(batch.LaneAtRest(1));
  batch.Step();  // sent at step 1, still pending delivery
  EXPECT_FALSE(batch.LaneAtRest(1));
  batch.Step();  // delivered: the relay holds it (u) and spikes at the next step
  EXPECT_FALSE(batch.LaneAtRest(1));
  for (int s = 0; s < 3; ++s) batch.Step();
  // The relay decays u and v fully (dU = dV = 4095) but its spike went on
  // into layer 1; clearing every compartment leaves nothing, since layer 1's
  // input arrived and was integrated steps ago and the relay's spike was
  // delivered.
  for (const auto& c : program.cores) {
    ASSERT_TRUE(batch.ResetCompartmentsAllLanes(c->id, 0, c->num_compartments).ok());
  }
  EXPECT_TRUE(batch.LaneAtRest(0));
  EXPECT_TRUE(batch.LaneAtRest(2));
  batch.ResetState();
  EXPECT_TRUE(batch.LaneAtRest(1));
  EXPECT_EQ(batch.current_step(), 0u);
}

TEST(BatchEngineTest, RefusesBadLanesAndOptions) {
  const ir::Program program = MakeProgram(Shape::kSan);
  EXPECT_EQ(BatchEngine::Create(program, 0).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(BatchEngine::Create(program, BatchEngine::kMaxLanes + 1).status().code(),
            StatusCode::kInvalidArgument);
  EngineOptions threads;
  threads.threads = 2;
  EXPECT_EQ(BatchEngine::Create(program, 4, threads).status().code(), StatusCode::kInvalidArgument);
  auto created = BatchEngine::Create(program, 4);
  ASSERT_TRUE(created.ok());
  BatchEngine batch = std::move(created).value();
  EXPECT_EQ(batch.SendInput(4, 0).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(batch.SendInput(0, batch.num_inputs()).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(batch.SendHostSpike(0, 999999, 0).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(batch.ResetCompartments(0, program.cores[0]->id, 0, 100000).code(),
            StatusCode::kInvalidArgument);
}

TEST(BatchEngineTest, HostQueueCapacityHoldsPerLane) {
  const ir::Program program = MakeProgram(Shape::kSan);
  EngineOptions options;
  options.max_host_spikes_per_step = 2;
  auto created = BatchEngine::Create(program, 2, options);
  ASSERT_TRUE(created.ok());
  BatchEngine batch = std::move(created).value();
  EXPECT_TRUE(batch.SendInput(0, 0).ok());
  EXPECT_TRUE(batch.SendInput(0, 1).ok());
  EXPECT_EQ(batch.SendInput(0, 2).code(), StatusCode::kResourceExhausted);
  EXPECT_TRUE(batch.SendInput(1, 2).ok());  // the other lane has its own queue
  batch.Step();
  EXPECT_TRUE(batch.SendInput(0, 2).ok());
}

TEST(BatchEngineTest, StepDoesNotAllocate) {
  const ir::Program program = MakeProgram(Shape::kSparseBiased);
  auto created = BatchEngine::Create(program, 20);
  ASSERT_TRUE(created.ok());
  BatchEngine batch = std::move(created).value();
  std::uint64_t x = 5;
  sddpg::testing::g_allocs = 0;
  sddpg::testing::g_count_allocs = true;
  for (int s = 0; s < 20; ++s) {
    for (std::uint32_t b = 0; b < 20; ++b) {
      for (std::uint32_t i = 0; i < batch.num_inputs(); ++i) {
        if (Lcg(x) & 1) (void)batch.SendInput(b, i);
      }
    }
    batch.Step();
  }
  sddpg::testing::g_count_allocs = false;
  EXPECT_EQ(sddpg::testing::g_allocs.load(), 0);
}

}  // namespace
}  // namespace sddpg::runtime
