// Large programs on one core of this machine (measured, wall time of the
// benchmark loop; the chip-time model is not consulted for any figure here).
//
// BM_FullChip: a synthetic full chip: 24 relays, then 127 layers of 1000
// neurons (one core each: 128 cores), each source reaching 32 random targets
// of the next layer through a sparse list, and a voltage bias just above
// what it takes to fire on its own; with the random synaptic input about
// 15 % of the neurons fire per step (reported as firing_fraction). Measures
// timesteps/s and synaptic events/s in both timing modes, and the memory
// footprint.
//
// BM_NirCnn: the NIR paper's CNN (cnn_sinabs.nir from the shared reference
// data, compiled as docs/NIR.md does: mixed signs, T = 300) with its
// convolutions as shared population tables (arg 0, `--conv shared`, the
// default) or folded into discrete lists (arg 1, `--conv dense`), stepped on
// synthetic Poisson events of its 2 x 34 x 34 input (kCnnInputRate per input
// and step, a fixed seed): timesteps/s and synaptic events/s. Without the
// reference data it is skipped outside CI and fails in CI (CI set); a file
// that is there but cannot be read or compiled fails the program.
// Results: docs/PERFORMANCE.md.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "sddpg/base/random.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/formats/nir.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"
#include "sddpg/runtime/timing_model.h"

namespace {

using sddpg::runtime::Counter;

const sddpg::ir::Program& FullChip() {
  static const sddpg::ir::Program program = [] {
    sddpg::runtime::SyntheticProgramSpec spec;
    spec.layer_sizes.assign(127, 1000);
    spec.compartments_per_core = 1000;
    spec.synapses_per_list = 32;
    spec.bias_mant = 2806;
    spec.weight_min = -30;
    spec.weight_max = 30;
    auto p = sddpg::runtime::MakeSyntheticProgram(spec);
    if (!p.ok()) std::abort();
    return std::move(*p);
  }();
  return program;
}

// What both benchmarks report of a run of state.iterations() steps: the
// step rate, synaptic events per second (measured), the fraction of
// compartments that fired per step, the cores and the engine's memory.
void ReportStepCounters(benchmark::State& state, const sddpg::runtime::Engine& engine) {
  const auto total = sddpg::runtime::TotalCounters(engine.counters());
  const double steps = static_cast<double>(state.iterations());
  state.counters["timesteps_per_s"] =
      benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["synaptic_events_per_s"] = benchmark::Counter(
      static_cast<double>(total[Counter::kSynapticOps]), benchmark::Counter::kIsRate);
  state.counters["firing_fraction"] =
      static_cast<double>(total[Counter::kSpikesOut]) / (steps * engine.num_compartments());
  state.counters["cores"] = engine.num_cores();
  state.counters["engine_MiB"] = static_cast<double>(engine.memory_bytes()) / (1 << 20);
}

void BM_FullChip(benchmark::State& state) {
  const bool cycle = state.range(0) == 1;
  auto engine = sddpg::runtime::Engine::Create(FullChip());
  if (!engine.ok()) {
    state.SkipWithError(engine.status().message().c_str());
    return;
  }
  sddpg::runtime::TimingOptions options;
  options.profile = sddpg::loihi::kSanafeProfile;
  auto timing = sddpg::runtime::TimingModel::Create(FullChip(), options);
  if (!timing.ok()) {
    state.SkipWithError(timing.status().message().c_str());
    return;
  }
  for (int warm = 0; warm < 20; ++warm) engine->Step();  // past the first wave
  engine->ResetCounters();
  if (!timing->Rebase(*engine).ok()) {
    state.SkipWithError("timing model refused the engine");
    return;
  }
  for (auto _ : state) {
    engine->Step();
    if (cycle) benchmark::DoNotOptimize(timing->Observe(*engine));
  }
  ReportStepCounters(state, *engine);
  state.counters["timing_KiB"] = static_cast<double>(timing->memory_bytes()) / 1024.0;
  state.SetLabel(cycle ? "cycle" : "functional");
}
BENCHMARK(BM_FullChip)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

constexpr double kCnnInputRate = 0.03;  // spike probability per input and step
constexpr int kCnnEventSteps = 1000;    // distinct input steps, then repeated
constexpr int kCnnTimesteps = 300;      // docs/NIR.md: N-MNIST's 3 x 100 ms at 1 ms

std::string CnnPath() {
  const char* env = std::getenv("SDDPG_SHARED_REFERENCE_DIR");
  const std::filesystem::path dir = env != nullptr ? env : SDDPG_SHARED_REFERENCE_DIR;
  return (dir / "nir" / "cnn_sinabs.nir").string();
}

bool RunningInCi() {
  const char* ci = std::getenv("CI");
  if (ci == nullptr) return false;
  const std::string value = ci;
  return !value.empty() && value != "0" && value != "false";
}

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "full_chip_bench: %s\n", what.c_str());
  std::exit(1);
}

// The CNN compiled one way, once per process.
const sddpg::ir::Program& Cnn(sddpg::compiler::ConvLowering conv) {
  static std::vector<std::pair<sddpg::compiler::ConvLowering, sddpg::ir::Program>> cache;
  for (const auto& [c, program] : cache) {
    if (c == conv) return program;
  }
  const std::string path = CnnPath();
  sddpg::formats::NirImportOptions nir;
  nir.timesteps = kCnnTimesteps;
  auto model = sddpg::formats::ReadNirModel(path, nir);
  if (!model.ok()) Fail(path + ": " + model.status().ToString());
  sddpg::compiler::CompileOptions options;
  options.timesteps = kCnnTimesteps;
  options.conv = conv;
  options.sign_handling = sddpg::compiler::SignHandling::kMixed;  // split signs do not fit
  auto compiled = sddpg::compiler::Compile(*model, options);
  if (!compiled.ok()) Fail(path + ": compile: " + compiled.status().ToString());
  cache.emplace_back(conv, std::move(compiled->program));
  return cache.back().second;
}

void BM_NirCnn(benchmark::State& state) {
  const bool dense = state.range(0) == 1;
  const std::string path = CnnPath();
  if (!std::filesystem::exists(path)) {
    const std::string why = "reference data not found at " + path +
                            " (it ships in ../shared/reference/; set SDDPG_SHARED_REFERENCE_DIR)";
    if (RunningInCi()) Fail(why + "; CI is set, so this fails");
    state.SkipWithError(why.c_str());
    return;
  }
  const sddpg::ir::Program& program =
      Cnn(dense ? sddpg::compiler::ConvLowering::kDense : sddpg::compiler::ConvLowering::kShared);
  auto engine = sddpg::runtime::Engine::Create(program);
  if (!engine.ok()) Fail(path + ": engine: " + engine.status().ToString());
  // Poisson events: the inputs that spike at each of kCnnEventSteps steps.
  const std::uint32_t inputs = engine->num_inputs();
  sddpg::Xoshiro256 rng(2026);
  std::vector<std::uint32_t> event_offset{0};
  std::vector<std::uint32_t> event_input;
  for (int t = 0; t < kCnnEventSteps; ++t) {
    for (std::uint32_t i = 0; i < inputs; ++i) {
      if (rng.NextUniform() < kCnnInputRate) event_input.push_back(i);
    }
    event_offset.push_back(static_cast<std::uint32_t>(event_input.size()));
  }
  auto step = [&](std::size_t t) {
    for (std::uint32_t e = event_offset[t]; e < event_offset[t + 1]; ++e) {
      if (!engine->SendInput(event_input[e]).ok()) Fail("SendInput refused an input");
    }
    engine->Step();
  };
  for (int warm = 0; warm < 50; ++warm) step(static_cast<std::size_t>(warm));
  engine->ResetCounters();
  std::size_t t = 50;
  for (auto _ : state) {
    step(t);
    t = t + 1 == kCnnEventSteps ? 0 : t + 1;
  }
  ReportStepCounters(state, *engine);
  const auto total = sddpg::runtime::TotalCounters(engine->counters());
  const double steps = static_cast<double>(state.iterations());
  state.counters["synaptic_events_per_step"] =
      static_cast<double>(total[Counter::kSynapticOps]) / steps;
  state.counters["sparse_fraction"] = static_cast<double>(total[Counter::kSynapticOpsSparse]) /
                                      static_cast<double>(total[Counter::kSynapticOps]);
  state.counters["input_events_per_step"] =
      static_cast<double>(event_input.size()) / kCnnEventSteps;
  state.SetLabel(dense ? "conv dense" : "conv shared");
}
BENCHMARK(BM_NirCnn)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
