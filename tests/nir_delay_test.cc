// NIR Delay nodes lowered onto Loihi's synaptic delays (issue 15): imported
// as per-synapse delays, computed by the float and integer references as
// y(t) = x(t - d), compiled into synapse formats with delay bits, stored in
// lnet schema 4, emulated with a per-core delay ring, exported back as Delay
// nodes. Every expected spike step is worked out by hand in the comments.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "nir_file.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/event_verify.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/fidelity/program_layers.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/event_runner.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg {
namespace {

using testing::kDt;
using testing::NirFile;

void Doubles(NirFile& f, const std::string& path, double value, hsize_t n) {
  f.Doubles(path, std::vector<double>(n, value), {n});
}

// NIR IF, r = 1 (gain 1), v_threshold = 1, v_reset = 0: v(t) = v(t-1)
// (1 - o(t-1)) + c(t), o = v > 1. A weight of 1.5 makes a neuron at rest
// spike at the step its input arrives, and only then.
void If(NirFile& f, const std::string& name, hsize_t n) {
  const std::string p = "/node/nodes/" + name;
  f.String(p + "/type", "IF");
  Doubles(f, p + "/r", 1.0, n);
  Doubles(f, p + "/v_threshold", 1.0, n);
  Doubles(f, p + "/v_reset", 0.0, n);
}

std::vector<double> Seconds(const std::vector<double>& steps) {
  std::vector<double> seconds;
  for (double s : steps) seconds.push_back(s * kDt);
  return seconds;
}

void DelaySeconds(NirFile& f, const std::string& name, const std::vector<double>& seconds) {
  f.String("/node/nodes/" + name + "/type", "Delay");
  f.Doubles("/node/nodes/" + name + "/delay", seconds, {seconds.size()});
}

void Delay(NirFile& f, const std::string& name, const std::vector<double>& steps) {
  DelaySeconds(f, name, Seconds(steps));
}

// Input(inputs) -> fc Affine (weights, bias) -> [Delay d of `delay_seconds`,
// when not empty] -> IF(bias.size()) -> Output, written to
// TestTempDir()/name.nir (so the fuzz_nir corpus, docs/NIR.md "Fuzzing",
// gets files with Delay nodes that parse).
std::string WriteAffineIf(const std::string& name, std::int64_t inputs,
                          const std::vector<float>& weights, const std::vector<float>& bias,
                          const std::vector<double>& delay_seconds) {
  const std::string path = testing::TestTempDir() + "/" + name + ".nir";
  NirFile f(path);
  f.Io("/node", "input", "Input", inputs);
  f.Affine("/node", "fc", weights, bias);
  If(f, "if", bias.size());
  f.Io("/node", "output", "Output", static_cast<std::int64_t>(bias.size()));
  if (delay_seconds.empty()) {
    f.Edges("/node", {{"input", "fc"}, {"fc", "if"}, {"if", "output"}});
  } else {
    DelaySeconds(f, "d", delay_seconds);
    f.Edges("/node", {{"input", "fc"}, {"fc", "d"}, {"d", "if"}, {"if", "output"}});
  }
  return path;
}

// Input(1) -> fc Affine [1.5] -> [Delay d, for delay_steps >= 0] -> IF -> Output.
std::string WriteChain(const std::string& name, int delay_steps) {
  return WriteAffineIf(
      name, 1, {1.5f}, {0.0f},
      delay_steps < 0 ? std::vector<double>{} : Seconds({static_cast<double>(delay_steps)}));
}

formats::NirImportOptions Options(int timesteps) {
  formats::NirImportOptions nir;
  nir.timesteps = timesteps;
  return nir;
}

// One sample per entry of `samples`: its (1-based step, input) spikes.
ir::EventStreams Events(int inputs, int timesteps,
                        const std::vector<std::vector<std::pair<int, int>>>& samples) {
  ir::EventStreams e;
  e.num_inputs = inputs;
  e.timesteps = timesteps;
  e.num_samples = static_cast<int>(samples.size());
  e.spikes.assign(static_cast<std::size_t>(inputs) * timesteps * samples.size(), 0);
  for (std::size_t s = 0; s < samples.size(); ++s) {
    for (const auto& [step, input] : samples[s]) {
      e.spikes[(s * timesteps + static_cast<std::size_t>(step - 1)) * inputs + input] = 1;
    }
  }
  return e;
}

using Steps = std::vector<std::vector<int>>;  // per output, 1-based spike steps

Steps TraceSteps(const runtime::EventRunResult& run, const ir::EventStreams& events,
                 int sample = 0) {
  const int outputs = run.trace.num_outputs;
  Steps steps(static_cast<std::size_t>(outputs));
  for (int t = 0; t < events.timesteps; ++t) {
    for (int o = 0; o < outputs; ++o) {
      const std::size_t at =
          (static_cast<std::size_t>(sample) * events.timesteps + t) * outputs + o;
      if (run.trace.values[at] != 0) steps[o].push_back(t + 1);
    }
  }
  return steps;
}

Steps EmulatorSteps(const ir::Program& program, const ir::EventStreams& events, int sample = 0) {
  auto run = runtime::RunEvents(program, events);
  EXPECT_TRUE(run.ok()) << run.status().ToString();
  return run.ok() ? TraceSteps(*run, events, sample) : Steps{};
}

Steps FloatSteps(const ir::SanModel& model, const ir::EventStreams& events) {
  auto exec = fidelity::FloatReferenceExecutor::Create(model);
  EXPECT_TRUE(exec.ok()) << exec.status().ToString();
  fidelity::FloatInference out;
  EXPECT_TRUE(exec->Run(events.Sample(0), events.timesteps, &out).ok());
  const int outputs = model.num_outputs();
  Steps steps(static_cast<std::size_t>(outputs));
  for (int t = 0; t < events.timesteps; ++t) {
    for (int o = 0; o < outputs; ++o) {
      if (out.output_trace[static_cast<std::size_t>(t) * outputs + o] != 0) {
        steps[o].push_back(t + 1);
      }
    }
  }
  return steps;
}

// The integer reference on the layers read back from the program's cores:
// a neuron spikes at step t when its voltage before the decision is above
// its threshold.
Steps IntegerSteps(const ir::Program& program, const ir::SanModel& model,
                   const ir::EventStreams& events) {
  auto layers = fidelity::ExtractQuantizedLayers(program);
  EXPECT_TRUE(layers.ok()) << layers.status().ToString();
  if (!layers.ok()) return {};
  auto exec = fidelity::QuantizedReferenceExecutor::Create(model, *layers);
  EXPECT_TRUE(exec.ok()) << exec.status().ToString();
  if (!exec.ok()) return {};
  fidelity::QuantizedInference out;
  EXPECT_TRUE(exec->Run(events.Sample(0), events.timesteps, &out, true).ok());
  const int last = static_cast<int>(model.layers.size()) - 1;
  const int outputs = model.num_outputs();
  Steps steps(static_cast<std::size_t>(outputs));
  for (int t = 0; t < events.timesteps; ++t) {
    for (int o = 0; o < outputs; ++o) {
      if (out.voltages[last][static_cast<std::size_t>(t) * outputs + o] >
          exec->threshold(last, o)) {
        steps[o].push_back(t + 1);
      }
    }
  }
  return steps;
}

ir::Program Compile(const ir::SanModel& model, int timesteps,
                    compiler::Placement placement = compiler::Placement::kPack) {
  compiler::CompileOptions options;
  options.timesteps = timesteps;
  options.placement = placement;
  auto compiled = compiler::Compile(model, options);
  EXPECT_TRUE(compiled.ok()) << compiled.status().ToString();
  return compiled.ok() ? std::move(compiled->program) : ir::Program{};
}

// ------------------------------------------------------------------ chain

// Inputs at steps 1, 4 and 9 of T = 10. Without the Delay the IF neuron
// spikes at the steps its input arrives: 1, 4, 9. With d = 3 every spike
// moves 3 steps later: 4, 7, and 12, which is past T and so never seen.
TEST(NirDelayTest, ChainSpikesShiftByTheDelayInAllThreeExecutors) {
  const int T = 10;
  const ir::EventStreams events = Events(1, T, {{{1, 0}, {4, 0}, {9, 0}}});
  ASSERT_OK_AND_ASSIGN(const ir::SanModel plain,
                       formats::ReadNirModel(WriteChain("delay_chain_plain", -1), Options(T)));
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_chain_3", 3), Options(T)));
  ASSERT_EQ(delayed.layers.size(), 1u);
  EXPECT_EQ(delayed.layers[0].dense.delays, (std::vector<std::uint8_t>{3}));
  EXPECT_EQ(delayed.layers[0].dense.bias_delays, (std::vector<std::uint8_t>{3}));
  EXPECT_FALSE(plain.layers[0].dense.HasDelays());

  const Steps undelayed = {{1, 4, 9}};
  const Steps shifted = {{4, 7}};
  EXPECT_EQ(FloatSteps(plain, events), undelayed);
  EXPECT_EQ(FloatSteps(delayed, events), shifted);
  const ir::Program plain_program = Compile(plain, T);
  const ir::Program program = Compile(delayed, T);
  EXPECT_EQ(EmulatorSteps(plain_program, events), undelayed);
  EXPECT_EQ(EmulatorSteps(program, events), shifted);
  EXPECT_EQ(IntegerSteps(program, delayed, events), shifted);
  // Spread over cores, the layer's core has nothing but the delayed input:
  // it goes quiet while the spike waits in its ring, and the idle-core skip
  // must still update it when the slot falls due.
  const ir::Program spread = Compile(delayed, T, compiler::Placement::kSpread);
  ASSERT_GT(spread.cores.size(), 1u);
  EXPECT_EQ(EmulatorSteps(spread, events), shifted);
  // The pipeline is unchanged: a delay adds steps to a synapse, not a hop.
  EXPECT_EQ(program.schedule->pipeline_depth, plain_program.schedule->pipeline_depth);

  ASSERT_OK_AND_ASSIGN(const fidelity::EventVerifyReport report,
                       fidelity::VerifyEvents(program, delayed, events));
  EXPECT_EQ(report.integer_counts_equal, 1);
  EXPECT_EQ(report.float_counts_equal, 1);
}

// Input at step 9 of sample 0 is delayed past T; sample 1 has no input. The
// spike still in the ring at the end of sample 0 must not reach sample 1
// (the host resets the state between samples, ring included).
TEST(NirDelayTest, DelayedInputPastTheWindowDoesNotLeakIntoTheNextSample) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_chain_leak", 3), Options(T)));
  const ir::Program program = Compile(delayed, T);
  const ir::EventStreams events = Events(1, T, {{{9, 0}}, {}});
  EXPECT_EQ(EmulatorSteps(program, events, 0), (Steps{{}}));
  EXPECT_EQ(EmulatorSteps(program, events, 1), (Steps{{}}));
}

// The program's own epoch schedule (engine.h's host loop: inputs in the
// input window, bias trains, resets; no host reset between epochs), one
// epoch per entry of `epochs` (1-based input steps of input 0). Returns per
// epoch the algorithmic steps (output window step - pipeline depth) at
// which output 0 spiked.
std::vector<std::vector<int>> RunScheduledEpochs(const ir::Program& program,
                                                 const std::vector<std::vector<int>>& epochs) {
  auto engine = runtime::Engine::Create(program);
  EXPECT_TRUE(engine.ok()) << engine.status().ToString();
  if (!engine.ok()) return {};
  const lnet::EpochScheduleT& schedule = *program.schedule;
  std::vector<std::vector<int>> out;
  for (const std::vector<int>& inputs : epochs) {
    out.emplace_back();
    for (std::uint32_t s = 1; s <= schedule.epoch_length; ++s) {
      if (std::find(inputs.begin(), inputs.end(), static_cast<int>(s)) != inputs.end() &&
          s >= schedule.input_window->first() && s <= schedule.input_window->last()) {
        EXPECT_TRUE(engine->SendInput(0).ok());
      }
      for (const auto& train : schedule.bias_trains) {
        if (s >= train->window->first() && s <= train->window->last()) {
          EXPECT_TRUE(engine->SendToAxon(train->chip, train->core, train->axon).ok());
        }
      }
      engine->Step();
      if (s >= schedule.output_window->first() && s <= schedule.output_window->last() &&
          engine->last_step_output_spikes()[0] != 0) {
        out.back().push_back(static_cast<int>(s - schedule.pipeline_depth));
      }
      for (const auto& reset : schedule.resets) {
        if (reset->step == s) {
          EXPECT_TRUE(
              engine->ResetCompartments(reset->core, reset->first_compartment, reset->count).ok());
        }
      }
    }
  }
  return out;
}

// The chain with d = 6 on the chip's own schedule (epoch of T + 2 = 12
// steps, the layer reset after chip step 12). Epoch 1 has inputs at 1, 4 and
// 9: outputs at 7 and 10; the third, due at step 15 (chip step 17), is
// still in the ring at the reset. Left there it would arrive at step 5 of
// epoch 2, its algorithmic step 3, inside the output window. Epoch 2 has no input, so no output;
// epoch 3 an input at 2: output at 8.
TEST(NirDelayTest, ScheduledResetsDropWhatTheDelayPushesPastTheWindow) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_chain_epochs", 6), Options(T)));
  const ir::Program program = Compile(delayed, T);
  ASSERT_FALSE(program.schedule->resets.empty());
  EXPECT_EQ(program.schedule->epoch_length, 12u);
  EXPECT_EQ(RunScheduledEpochs(program, {{1, 4, 9}, {}, {2}}),
            (std::vector<std::vector<int>>{{7, 10}, {}, {8}}));
}

// ----------------------------------------------------- per target / source

// Input(2) -> Affine W = [[1.5, 0], [0, 1.5], [0, 0]], b = [0, 0, 0.6] ->
// Delay [2, 5, 3] steps -> IF(3). x0 at step 1, x1 at step 2, T = 10:
//   out 0: 1 + 2 = step 3;  out 1: 2 + 5 = step 7;
//   out 2: its bias is delayed too (NIR y(t) = x(t - d), x = 0 before step
//          1): it starts at step 4, v = 0.6, 1.2 (spike at 5), 0.6, 1.2
//          (spike at 7), 0.6, 1.2 (spike at 9), 0.6: steps 5, 7, 9
//          (undelayed it would be 2, 4, 6, 8, 10).
TEST(NirDelayTest, PerTargetDelaysIncludingTheBias) {
  const int T = 10;
  const std::string path =
      WriteAffineIf("delay_per_target", 2, {1.5f, 0.0f, 0.0f, 1.5f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.6f},
                    Seconds({2, 5, 3}));
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, Options(T)));
  EXPECT_EQ(model.layers[0].dense.delays, (std::vector<std::uint8_t>{2, 2, 5, 5, 3, 3}));
  EXPECT_EQ(model.layers[0].dense.bias_delays, (std::vector<std::uint8_t>{2, 5, 3}));
  EXPECT_EQ(model.layers[0].dense.name, "fc");  // its Affine's name, not the Delay's
  const ir::EventStreams events = Events(2, T, {{{1, 0}, {2, 1}}});
  const Steps expected = {{3}, {7}, {5, 7, 9}};
  EXPECT_EQ(FloatSteps(model, events), expected);
  const ir::Program program = Compile(model, T);
  EXPECT_EQ(EmulatorSteps(program, events), expected);
  EXPECT_EQ(IntegerSteps(program, model, events), expected);
}

// Input(2) -> fc1 [1.5 I] -> [Delay d1 of `first` steps, when not empty] ->
// IF(2) -> Delay d2 of `second` steps -> fc2 [1.5, 1.5] -> IF(1).
void WriteTwoLayers(const std::string& path, const std::vector<double>& first,
                    const std::vector<double>& second) {
  NirFile f(path);
  f.Io("/node", "input", "Input", 2);
  f.Affine("/node", "fc1", {1.5f, 0.0f, 0.0f, 1.5f}, {0.0f, 0.0f});
  If(f, "if1", 2);
  Delay(f, "d2", second);
  f.Affine("/node", "fc2", {1.5f, 1.5f}, {0.0f});
  If(f, "if2", 1);
  f.Io("/node", "output", "Output", 1);
  Edges edges = {{"input", "fc1"}, {"fc1", "if1"}};
  if (!first.empty()) {
    Delay(f, "d1", first);
    edges = {{"input", "fc1"}, {"fc1", "d1"}, {"d1", "if1"}};
  }
  edges.insert(edges.end(), {{"if1", "d2"}, {"d2", "fc2"}, {"fc2", "if2"}, {"if2", "output"}});
  f.Edges("/node", edges);
}

// Input(2) -> fc1 [1.5 I] -> IF(2) -> Delay [1, 4] -> fc2 [1.5, 1.5] -> IF(1).
void WritePerSourceDelays(const std::string& path) { WriteTwoLayers(path, {}, {1, 4}); }

// Input(2) -> fc1 [[1.5, 0], [0, 1.5]] -> if1 IF(2) -> Delay [1, 4] ->
// fc2 [[1.5, 1.5]] -> if2 IF(1). x0 at step 1 makes if1 neuron 0 spike at
// 1, which reaches if2 at 1 + 1 = 2; x1 at step 2 makes neuron 1 spike at
// 2, reaching if2 at 2 + 4 = 6. Each arrival alone (1.5 > 1) spikes if2
// from rest, so it spikes at 2 and 6 (at 1 and 2 without the Delay).
TEST(NirDelayTest, PerSourceDelaysBetweenHiddenLayers) {
  const int T = 10;
  const std::string path = testing::TestTempDir() + "/delay_per_source.nir";
  WritePerSourceDelays(path);
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, Options(T)));
  ASSERT_EQ(model.layers.size(), 2u);
  EXPECT_FALSE(model.layers[0].dense.HasDelays());
  EXPECT_EQ(model.layers[1].dense.delays, (std::vector<std::uint8_t>{1, 4}));
  EXPECT_EQ(model.layers[1].dense.bias_delays, (std::vector<std::uint8_t>{0}));
  const ir::EventStreams events = Events(2, T, {{{1, 0}, {2, 1}}});
  const Steps expected = {{2, 6}};
  EXPECT_EQ(FloatSteps(model, events), expected);
  const ir::Program program = Compile(model, T);
  EXPECT_EQ(EmulatorSteps(program, events), expected);
  EXPECT_EQ(IntegerSteps(program, model, events), expected);
}

// The same per-source delays spread over cores and stepped by 1, 2 and 3
// threads: the delayed layer's core sits in another share than its sources
// (its ring is filled by another thread's messages), and every thread count
// must give the one-thread spikes step by step and the same counters. The
// one-thread run must also give the hand-worked spikes of the test above.
TEST(NirDelayTest, DelayedCoresOnThreadsGiveTheSingleThreadRun) {
  const int T = 10;
  const std::string path = testing::TestTempDir() + "/delay_threads.nir";
  WritePerSourceDelays(path);
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, Options(T)));
  const ir::Program program = Compile(model, T, compiler::Placement::kSpread);
  ASSERT_GE(program.cores.size(), 3u);
  ASSERT_EQ(EmulatorSteps(program, Events(2, T, {{{1, 0}, {2, 1}}})), (Steps{{2, 6}}));
  struct Trace {
    std::vector<std::vector<std::uint32_t>> spikes;
    std::vector<runtime::CoreCounters> counters;
  };
  const auto run = [&](std::uint32_t threads) {
    runtime::EngineOptions options;
    options.threads = threads;
    auto engine = runtime::Engine::Create(program, options);
    EXPECT_TRUE(engine.ok()) << engine.status().ToString();
    Trace t;
    if (!engine.ok()) return t;
    std::uint64_t x = 11;
    for (int s = 1; s <= 60; ++s) {
      for (std::uint32_t i = 0; i < engine->num_inputs(); ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        if ((x >> 62) == 0) {
          EXPECT_TRUE(engine->SendInput(i).ok());
        }
      }
      engine->Step();
      const auto last = engine->last_step_spikes();
      t.spikes.emplace_back(last.begin(), last.end());
    }
    t.counters.assign(engine->counters().begin(), engine->counters().end());
    return t;
  };
  const Trace one = run(1);
  std::size_t spikes = 0;
  for (const auto& s : one.spikes) spikes += s.size();
  ASSERT_GT(spikes, 60u);  // the random input keeps every layer busy
  for (std::uint32_t threads : {2u, 3u}) {
    const Trace many = run(threads);
    ASSERT_EQ(many.spikes, one.spikes) << threads << " threads";
    ASSERT_EQ(many.counters.size(), one.counters.size());
    for (std::size_t k = 0; k < one.counters.size(); ++k) {
      EXPECT_EQ(many.counters[k].value, one.counters[k].value) << threads << " threads, core " << k;
    }
  }
}

// Input(1) -> fc [0.625] -> Delay 2 -> IF with a recurrent Linear [0.75].
// Inputs at steps 1, 2, 4 arrive at 3, 4, 6:
//   t3: v = 0.625; t4: 1.25 (spike); t5: 0 + 0.75 (its own spike of t4)
//   = 0.75; t6: 0.75 + 0.625 = 1.375 (spike, only thanks to the recurrent
//   term); t7: 0.75, then 0.75 to the end. Spikes at 4 and 6.
TEST(NirDelayTest, RecurrentLayerWithADelayedForwardEdge) {
  const int T = 10;
  const std::string path = testing::TestTempDir() + "/delay_recurrent.nir";
  {
    NirFile f(path);
    f.Io("/node", "input", "Input", 1);
    f.Affine("/node", "fc", {0.625f}, {0.0f});
    Delay(f, "d", {2});
    If(f, "if", 1);
    f.Linear("/node", "w_rec", {0.75f}, 1);
    f.Io("/node", "output", "Output", 1);
    f.Edges("/node", {{"input", "fc"},
                      {"fc", "d"},
                      {"d", "if"},
                      {"if", "w_rec"},
                      {"w_rec", "if"},
                      {"if", "output"}});
  }
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, Options(T)));
  ASSERT_TRUE(model.layers[0].recurrent.has_value());
  const ir::EventStreams events = Events(1, T, {{{1, 0}, {2, 0}, {4, 0}}});
  const Steps expected = {{4, 6}};
  EXPECT_EQ(FloatSteps(model, events), expected);
  const ir::Program program = Compile(model, T);
  EXPECT_EQ(EmulatorSteps(program, events), expected);
  EXPECT_EQ(IntegerSteps(program, model, events), expected);
}

// ---------------------------------------------------------------- refusals

std::string WriteChainSeconds(const std::string& name, double seconds) {
  return WriteAffineIf(name, 1, {1.5f}, {0.0f}, {seconds});
}

TEST(NirDelayTest, NonIntegralDelayIsRefusedNamingTheNodeValueAndDt) {
  EXPECT_STATUS(formats::ReadNirModel(WriteChainSeconds("delay_half", 2.5e-4)).status(),
                StatusCode::kUnimplemented,
                "node 'd' (Delay): delay = 0.00025 s at element 0 is 2.5 steps of dt = 0.0001 s, "
                "not a whole number of steps");
  EXPECT_STATUS(formats::ReadNirModel(WriteChainSeconds("delay_negative", -2e-4)).status(),
                StatusCode::kUnimplemented, "not a whole number of steps >= 0");
}

TEST(NirDelayTest, DelayOverTheLimitIsRefusedNamingTheLimit) {
  // 63 steps is the largest (6 delay bits); 64 is refused.
  ASSERT_OK(formats::ReadNirModel(WriteChainSeconds("delay_63", 63 * kDt)).status());
  EXPECT_STATUS(formats::ReadNirModel(WriteChainSeconds("delay_64", 64 * kDt)).status(),
                StatusCode::kUnimplemented,
                "node 'd' (Delay): delay = 0.0064 s at element 0 is 64 steps of dt = 0.0001 s, "
                "over the limit of 63 steps (6 synaptic delay bits, an assumption");
}

TEST(NirDelayTest, DelayBetweenTwoLinearNodesOrOnTheRecurrentPathIsRefused) {
  const std::string between = testing::TestTempDir() + "/delay_between.nir";
  {
    NirFile f(between);
    f.Io("/node", "input", "Input", 1);
    f.Affine("/node", "fc1", {1.5f}, {0.0f});
    Delay(f, "d", {2});
    f.Affine("/node", "fc2", {1.0f}, {0.0f});
    If(f, "if", 1);
    f.Io("/node", "output", "Output", 1);
    f.Edges("/node",
            {{"input", "fc1"}, {"fc1", "d"}, {"d", "fc2"}, {"fc2", "if"}, {"if", "output"}});
  }
  EXPECT_STATUS(formats::ReadNirModel(between).status(), StatusCode::kUnimplemented,
                "node 'fc2' (Affine) follows the Delay after a linear node");
  const std::string recurrent = testing::TestTempDir() + "/delay_on_recurrence.nir";
  {
    NirFile f(recurrent);
    f.Io("/node", "input", "Input", 1);
    f.Affine("/node", "fc", {1.5f}, {0.0f});
    If(f, "if", 1);
    f.Linear("/node", "w_rec", {0.5f}, 1);
    Delay(f, "d", {2});
    f.Io("/node", "output", "Output", 1);
    f.Edges("/node", {{"input", "fc"},
                      {"fc", "if"},
                      {"if", "w_rec"},
                      {"w_rec", "d"},
                      {"d", "if"},
                      {"if", "output"}});
  }
  EXPECT_STATUS(formats::ReadNirModel(recurrent).status(), StatusCode::kUnimplemented,
                "are on its recurrent path");
}

// ------------------------------------------------------------------- lnet

// Input(1) -> Affine n x 1 of 1.5 -> [Delay 3] -> IF(n).
std::string WriteFan(const std::string& name, bool delayed, hsize_t n = 6) {
  return WriteAffineIf(name, 1, std::vector<float>(n, 1.5f), std::vector<float>(n, 0.0f),
                       delayed ? Seconds(std::vector<double>(n, 3.0)) : std::vector<double>{});
}

// Synapse memory (LOIHI.md, nengo-loihi bits_per_axon): a chunk of n
// entries costs n * entry bits + a 10-bit header, rounded up to 64-bit
// words. The relay's list into the layer has 6 dense entries of 8 weight
// bits: 6 * 8 + 10 = 58 -> 64 bits. A delay of 3 needs 2 delay bits per
// entry: 6 * 10 + 10 = 70 -> 128 bits, so the core holds exactly 64 bits
// more; the two host axons' 1-entry lists cost 64 bits either way.
TEST(NirDelayTest, LnetStoresDelaysAsVersion4AndCountsTheirMemory) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel plain,
                       formats::ReadNirModel(WriteFan("delay_lnet_plain", false), Options(T)));
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteFan("delay_lnet_3", true), Options(T)));
  const ir::Program plain_program = Compile(plain, T);
  const ir::Program program = Compile(delayed, T);
  EXPECT_EQ(ir::WrittenSchemaVersion(plain_program), 1u);
  EXPECT_FALSE(ir::UsesSynapticDelays(plain_program));
  for (const auto& core : plain_program.cores) {
    EXPECT_TRUE(core->synapse_delay.empty());
    EXPECT_TRUE(core->axon_delay_bits.empty());
  }
  EXPECT_EQ(ir::WrittenSchemaVersion(program), 4u);
  ASSERT_EQ(program.cores.size(), 1u);
  const lnet::CoreT& core = *program.cores[0];
  ASSERT_EQ(core.synapse_delay.size(), core.synapses.size());
  int delayed_synapses = 0;
  for (std::size_t s = 0; s < core.synapses.size(); ++s) {
    if (core.synapse_delay[s] != 0) {
      EXPECT_EQ(core.synapse_delay[s], 3);
      ++delayed_synapses;
    }
  }
  EXPECT_EQ(delayed_synapses, 6);
  EXPECT_EQ(*std::max_element(core.axon_delay_bits.begin(), core.axon_delay_bits.end()), 2);
  EXPECT_EQ(core.synapse_bits, plain_program.cores[0]->synapse_bits + 64);

  ASSERT_OK_AND_ASSIGN(const std::vector<std::uint8_t> bytes, formats::SerializeProgram(program));
  ASSERT_OK_AND_ASSIGN(const ir::Program back, formats::ParseProgram(bytes, "delayed.lnet"));
  EXPECT_EQ(back.schema_version, 4u);
  EXPECT_EQ(back.cores[0]->synapse_delay, core.synapse_delay);
  EXPECT_EQ(back.cores[0]->axon_delay_bits, core.axon_delay_bits);
  ASSERT_OK_AND_ASSIGN(const std::vector<std::uint8_t> plain_bytes,
                       formats::SerializeProgram(plain_program));
  ASSERT_OK_AND_ASSIGN(const ir::Program plain_back,
                       formats::ParseProgram(plain_bytes, "plain.lnet"));
  EXPECT_EQ(plain_back.schema_version, 1u);
}

TEST(NirDelayTest, ValidatorRefusesCorruptDelayTables) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_corrupt", 3), Options(T)));
  const ir::Program program = Compile(delayed, T);
  ASSERT_OK(ir::ValidateProgram(program));
  std::size_t at = 0;
  while (program.cores[0]->synapse_delay[at] == 0) ++at;
  std::uint32_t axon = 0;
  while (program.cores[0]->axon_synapse_offset[axon + 1] <= at) ++axon;
  {
    ir::Program p = Compile(delayed, T);
    p.cores[0]->synapse_delay[at] = 4;  // 2 delay bits hold 0..3
    EXPECT_STATUS(ir::ValidateProgram(p), StatusCode::kInvalidArgument,
                  "delay 4 steps does not fit its 2 delay bits (at most 3)");
  }
  {
    ir::Program p = Compile(delayed, T);
    p.cores[0]->axon_delay_bits[axon] = 7;
    EXPECT_STATUS(ir::ValidateProgram(p), StatusCode::kInvalidArgument,
                  "7 delay bits, over the limit of 6");
  }
  {
    ir::Program p = Compile(delayed, T);
    p.cores[0]->synapse_delay.pop_back();
    EXPECT_STATUS(ir::ValidateProgram(p), StatusCode::kInvalidArgument, "synapse_delay has");
  }
  {
    // More delay bits than the compiler chose: the stored synapse_bits no
    // longer match what the lists cost. A 5-entry dense list costs
    // 5 * (8 + 2) + 10 = 60 -> 64 bits with the 2 delay bits a delay of 3
    // needs, and 5 * (8 + 3) + 10 = 65 -> 128 bits with 3.
    ASSERT_OK_AND_ASSIGN(const ir::SanModel fan,
                         formats::ReadNirModel(WriteFan("delay_corrupt_fan", true, 5), Options(T)));
    ir::Program p = Compile(fan, T);
    ASSERT_OK(ir::ValidateProgram(p));
    std::uint32_t list = 0;
    while (p.cores[0]->axon_delay_bits[list] == 0) ++list;
    ASSERT_EQ(p.cores[0]->axon_delay_bits[list], 2);
    p.cores[0]->axon_delay_bits[list] = 3;
    EXPECT_STATUS(ir::ValidateProgram(p), StatusCode::kInvalidArgument,
                  "does not match its synapse lists, which need");
  }
}

// --------------------------------------------------------------- runtime

TEST(NirDelayTest, BatchEngineRefusesAProgramWithDelays) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_batch", 3), Options(T)));
  const ir::Program program = Compile(delayed, T);
  EXPECT_STATUS(runtime::BatchEngine::Create(program, 4).status(), StatusCode::kUnimplemented,
                "synaptic delays (lnet schema 4), which the batched engine does not step");
  // RunEvents asked for lanes runs such a program one sample at a time, with
  // the chain's hand-worked spikes (d = 3: inputs at 1, 4, 9 -> 4, 7; an
  // input at 9 is delayed past T and does not reach the next sample).
  const ir::EventStreams events = Events(1, T, {{{1, 0}, {4, 0}, {9, 0}}, {{9, 0}}, {}});
  runtime::EventRunOptions options;
  options.cycle_timing = false;
  options.batch = 4;
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult run,
                       runtime::RunEvents(program, events, options));
  EXPECT_EQ(run.lanes, 1u);
  EXPECT_EQ(TraceSteps(run, events, 0), (Steps{{4, 7}}));
  EXPECT_EQ(TraceSteps(run, events, 1), (Steps{{}}));
  EXPECT_EQ(TraceSteps(run, events, 2), (Steps{{}}));
  EXPECT_EQ(run.counts.counts, (std::vector<std::int64_t>{2, 0, 0}));
}

TEST(NirDelayTest, EngineStepsWithDelaysWithoutAllocating) {
  const int T = 10;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel delayed,
                       formats::ReadNirModel(WriteChain("delay_alloc", 3), Options(T)));
  const ir::Program program = Compile(delayed, T);
  ASSERT_OK_AND_ASSIGN(runtime::Engine e, runtime::Engine::Create(program));
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  std::uint64_t spikes = 0;
  for (int s = 1; s <= 200; ++s) {
    if (s % 3 == 0 && !e.SendInput(0).ok()) break;
    e.Step();
    spikes += e.last_step_spikes().size();
  }
  e.ResetState();
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
  EXPECT_GT(spikes, 60u);  // the relay and the delayed layer both fire
}

// ------------------------------------------------------------------ export

TEST(NirDelayTest, ExportWritesDelayNodesAndRoundTripsBitExact) {
  const int T = 10;
  const std::string path = testing::TestTempDir() + "/delay_export_src.nir";
  WriteTwoLayers(path, {2, 5}, {1, 4});
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, Options(T)));
  const std::string exported = testing::TestTempDir() + "/delay_export_out.nir";
  formats::NirExportOptions options;
  options.dt_s = kDt;
  ASSERT_OK(formats::WriteNirModel(model, exported, options));
  ASSERT_OK_AND_ASSIGN(const ir::SanModel back, formats::ReadNirModel(exported, Options(T)));
  ASSERT_EQ(back.layers.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(back.layers[k].dense.weights, model.layers[k].dense.weights) << k;
    EXPECT_EQ(back.layers[k].dense.delays, model.layers[k].dense.delays) << k;
  }
  // x0 at 1 -> if1 n0 at 1 + 2 = 3 -> if2 at 3 + 1 = 4; x1 at 1 -> if1 n1
  // at 1 + 5 = 6 -> if2 at 6 + 4 = 10.
  const ir::EventStreams events = Events(2, T, {{{1, 0}, {1, 1}}});
  const Steps expected = {{4, 10}};
  const ir::Program a = Compile(model, T);
  const ir::Program b = Compile(back, T);
  EXPECT_EQ(EmulatorSteps(a, events), expected);
  EXPECT_EQ(EmulatorSteps(b, events), expected);
  ASSERT_EQ(a.cores.size(), b.cores.size());
  for (std::size_t c = 0; c < a.cores.size(); ++c) {
    EXPECT_EQ(a.cores[c]->synapse_delay, b.cores[c]->synapse_delay) << c;
    EXPECT_EQ(a.cores[c]->synapse_bits, b.cores[c]->synapse_bits) << c;
    ASSERT_EQ(a.cores[c]->synapses.size(), b.cores[c]->synapses.size()) << c;
    for (std::size_t s = 0; s < a.cores[c]->synapses.size(); ++s) {
      EXPECT_EQ(a.cores[c]->synapses[s].weight(), b.cores[c]->synapses[s].weight());
      EXPECT_EQ(a.cores[c]->synapses[s].compartment(), b.cores[c]->synapses[s].compartment());
    }
  }
}

}  // namespace
}  // namespace sddpg
