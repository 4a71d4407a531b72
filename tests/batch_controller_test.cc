// RunControllerBatched against one Controller running the same inferences
// in order (Act / ActOnSpikes): every ActResult field (the doubles compared
// exactly), the layer counts, the per-core counters summed over the run and
// the host work must be identical, for lane counts that do and do not divide
// the number of inferences, with action noise (the decoder's random stream
// must advance in inference order), from rates and from spikes. Runs
// that cannot be batched are refused, not approximated.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/runtime/batch_controller.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/synthetic_program.h"

namespace sddpg::runtime {
namespace {

std::uint64_t Lcg(std::uint64_t& x) {
  x = x * 6364136223846793005ull + 1442695040888963407ull;
  return x >> 33;
}

// The synthetic SAN with a staggered reset plan as the compiler writes one:
// the relays cleared at step T + 1 (after their last input), layer i at
// T + 2 + i, so every epoch ends at rest.
ir::Program San() {
  auto made = MakeSyntheticProgram(SyntheticProgramSpec{});
  EXPECT_TRUE(made.ok()) << made.status().ToString();
  ir::Program program = std::move(made).value();
  lnet::EpochScheduleT& schedule = *program.schedule;
  for (const auto& core : program.cores) {
    for (const auto& slice : core->slices) {
      const std::uint32_t depth = slice->role == lnet::SliceRole::InputRelay ? 1 : slice->layer + 2;
      auto reset = std::make_unique<lnet::ResetActionT>();
      reset->step = schedule.timesteps + depth;
      reset->core = core->id;
      reset->first_compartment = slice->first_compartment;
      reset->count = slice->count;
      schedule.resets.push_back(std::move(reset));
    }
  }
  std::stable_sort(schedule.resets.begin(), schedule.resets.end(),
                   [](const auto& a, const auto& b) { return a->step < b->step; });
  return program;
}

ControllerConfig FunctionalConfig() {
  ControllerConfig config;
  config.timing = TimingMode::kFunctional;
  config.seed = 11;
  config.noise_seed = 12;
  config.decoder.action_noise = 0.05;
  return config;
}

// Probabilities in [0, 1] with a few out of range and NaN (clamped).
std::vector<float> Rates(int inferences, int inputs) {
  std::vector<float> p(static_cast<std::size_t>(inferences) * inputs);
  std::uint64_t x = 3;
  for (float& v : p) v = static_cast<float>(Lcg(x) % 1000) / 999.0f;
  p[5] = 1.5f;
  p[7] = -0.25f;
  p[30] = std::numeric_limits<float>::quiet_NaN();
  return p;
}

void ExpectSameAsSequential(const ir::Program& program, const ControllerConfig& config,
                            std::uint32_t lanes, int inferences, bool from_spikes) {
  auto controller = Controller::Create(program, config);
  ASSERT_TRUE(controller.ok()) << controller.status().ToString();
  const int inputs = controller->num_inputs();
  const std::size_t window = static_cast<std::size_t>(controller->timesteps()) * inputs;
  const std::vector<float> rates = Rates(inferences, inputs);
  std::vector<std::uint8_t> spikes(window * inferences);
  std::uint64_t x = 9;
  for (auto& s : spikes) s = (Lcg(x) % 3) == 0;

  std::vector<ActResult> want(inferences);
  std::vector<std::uint64_t> want_layers;
  for (int n = 0; n < inferences; ++n) {
    controller->mutable_engine().ClearLayerCounts();
    const ControllerStatus status =
        from_spikes
            ? controller->ActOnSpikes(std::span(spikes).subspan(n * window, window), &want[n])
            : controller->Act(std::span(rates).subspan(n * inputs, inputs), &want[n]);
    ASSERT_EQ(status, ControllerStatus::kOk);
    const auto l = controller->engine().layer_spike_counts();
    want_layers.insert(want_layers.end(), l.begin(), l.end());
  }

  BatchRunOptions options;
  options.lanes = lanes;
  options.layer_spikes = true;
  auto run = from_spikes ? RunControllerBatched(program, config, {}, spikes, options)
                         : RunControllerBatched(program, config, rates, {}, options);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  ASSERT_EQ(run->results.size(), want.size());
  std::uint64_t spikes_seen = 0;
  for (int n = 0; n < inferences; ++n) {
    const ActResult& a = want[n];
    const ActResult& b = run->results[n];
    EXPECT_EQ(b.counts[0], a.counts[0]) << n;
    EXPECT_EQ(b.counts[1], a.counts[1]) << n;
    EXPECT_EQ(b.command.left_mps, a.command.left_mps) << n;
    EXPECT_EQ(b.command.right_mps, a.command.right_mps) << n;
    EXPECT_EQ(b.command.angular_radps, a.command.angular_radps) << n;
    EXPECT_EQ(b.inputs_clamped, a.inputs_clamped) << n;
    EXPECT_EQ(b.chip_energy_uj, a.chip_energy_uj) << n;
    EXPECT_EQ(b.host_energy_uj, a.host_energy_uj) << n;
    EXPECT_EQ(b.host_time_us, a.host_time_us) << n;
    EXPECT_EQ(b.chip_time_us, 0.0);
    EXPECT_EQ(b.synaptic_ops, a.synaptic_ops) << n;
    EXPECT_EQ(b.spikes, a.spikes) << n;
    spikes_seen += a.spikes;
  }
  EXPECT_GT(spikes_seen, 1000u * inferences) << "the inputs should drive the network";
  EXPECT_EQ(run->layer_spikes, want_layers);
  const auto counters = controller->engine().counters();
  ASSERT_EQ(run->counters.size(), counters.size());
  for (std::size_t k = 0; k < counters.size(); ++k) EXPECT_EQ(run->counters[k], counters[k]) << k;
  const x86_host::HostWork& w = controller->host_work();
  EXPECT_EQ(run->host_work.steps, w.steps);
  EXPECT_EQ(run->host_work.input_spikes, w.input_spikes);
  EXPECT_EQ(run->host_work.bias_spikes, w.bias_spikes);
  EXPECT_EQ(run->host_work.reset_writes, w.reset_writes);
  EXPECT_EQ(run->host_work.compartments_reset, w.compartments_reset);
  EXPECT_EQ(run->host_work.channel_words_in, w.channel_words_in);
  EXPECT_EQ(run->host_work.channel_words_out, w.channel_words_out);
}

TEST(BatchControllerTest, RatesInLanesEqualTheSequentialController) {
  const ir::Program program = San();
  for (std::uint32_t lanes : {1u, 3u, 8u, 64u}) {
    SCOPED_TRACE(lanes);
    ExpectSameAsSequential(program, FunctionalConfig(), lanes, 70, false);
  }
}

TEST(BatchControllerTest, SpikesEqualTheSequentialController) {
  const ir::Program program = San();
  ControllerConfig config = FunctionalConfig();
  config.energy_profile = "sanafe";
  ExpectSameAsSequential(program, config, 17, 40, true);
}

TEST(BatchControllerTest, RefusesWhatItCannotReproduce) {
  const ir::Program program = San();
  const std::vector<float> rates = Rates(4, 24);
  ControllerConfig cycle = FunctionalConfig();
  cycle.timing = TimingMode::kCycle;
  EXPECT_FALSE(BatchIneligibility(cycle).empty());
  EXPECT_EQ(RunControllerBatched(program, cycle, rates, {}).status().code(),
            StatusCode::kUnimplemented);
  ControllerConfig none = FunctionalConfig();
  none.reset = x86_host::ResetPolicy::kNone;
  EXPECT_EQ(RunControllerBatched(program, none, rates, {}).status().code(),
            StatusCode::kUnimplemented);
  EXPECT_EQ(RunControllerBatched(program, FunctionalConfig(), std::span(rates).first(30), {})
                .status()
                .code(),
            StatusCode::kInvalidArgument);
}

TEST(BatchControllerTest, AnInferenceThatDoesNotEndAtRestIsRefused) {
  // The synthetic SAN as generated has no reset plan: with the staggered
  // policy nothing is cleared, and layer 3's spikes at the last step are
  // still in flight to the output layer when the epoch ends (the next
  // inference would receive them). ResetPolicy::kEpoch clears the
  // compartments at the last step, but those messages are in flight too.
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  ASSERT_TRUE(program.ok());
  const std::vector<float> rates = Rates(5, 24);
  EXPECT_EQ(RunControllerBatched(*program, FunctionalConfig(), rates, {}).status().code(),
            StatusCode::kUnimplemented);
  ControllerConfig epoch = FunctionalConfig();
  epoch.reset = x86_host::ResetPolicy::kEpoch;
  EXPECT_EQ(RunControllerBatched(San(), epoch, rates, {}).status().code(),
            StatusCode::kUnimplemented);
}

}  // namespace
}  // namespace sddpg::runtime
