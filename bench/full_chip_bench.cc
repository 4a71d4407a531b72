// A synthetic full chip: 24 relays, then 127 layers of 1000 neurons (one core
// each: 128 cores), each source reaching 32 random targets of the next layer
// through a sparse list, and a voltage bias just above what it takes to fire
// on its own; with the random synaptic input about 15 % of the neurons fire
// per step (reported as firing_fraction). Measures timesteps/s and synaptic events/s in both
// timing modes, and the memory footprint. Results: docs/PERFORMANCE.md.
#include <cstdlib>

#include <benchmark/benchmark.h>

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
  const auto total = sddpg::runtime::TotalCounters(engine->counters());
  const double steps = static_cast<double>(state.iterations());
  state.counters["timesteps_per_s"] =
      benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["synaptic_events_per_s"] = benchmark::Counter(
      static_cast<double>(total[Counter::kSynapticOps]), benchmark::Counter::kIsRate);
  state.counters["firing_fraction"] =
      static_cast<double>(total[Counter::kSpikesOut]) / (steps * engine->num_compartments());
  state.counters["cores"] = engine->num_cores();
  state.counters["engine_MiB"] = static_cast<double>(engine->memory_bytes()) / (1 << 20);
  state.counters["timing_KiB"] = static_cast<double>(timing->memory_bytes()) / 1024.0;
  state.SetLabel(cycle ? "cycle" : "functional");
}
BENCHMARK(BM_FullChip)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
