// Cycle-level timing model throughput (Google Benchmark; Release, one core).
//
//  BM_SanLikeInference/0  functional mode: the engine alone.
//  BM_SanLikeInference/1  cycle mode: the same engine plus TimingModel::Observe
//                         after every step (sanafe profile).
// The workload is engine_bench's: a synthetic program shaped like the
// compiled reference SAN at T = 5 (24 relays, layers 256-256-256-2 on 4
// cores, dense lists), a 10-step epoch with inputs firing with p = 0.5 at
// steps 1..5, and a reset of every compartment after the epoch. The ratio of
// the two inferences_per_s figures is the timing model's overhead.
//
//  BM_MeshContention      cycle mode on a program whose cores are spread
//                         over the 8 x 4 mesh (one layer core per tile
//                         column), so that messages cross several links and
//                         queue: the heap path of the network model.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <vector>

#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"
#include "sddpg/runtime/timing_model.h"

namespace sddpg::runtime {
namespace {

constexpr int kSteps = 10;
constexpr int kInputSteps = 5;
constexpr int kPatterns = 256;

std::uint64_t Lcg(std::uint64_t& x) {
  x = x * 6364136223846793005ull + 1442695040888963407ull;
  return x >> 11;
}

void RunInferences(benchmark::State& state, const ir::Program& program, bool cycle) {
  auto created = Engine::Create(program);
  if (!created.ok()) {
    state.SkipWithError(created.status().ToString().c_str());
    return;
  }
  Engine engine = std::move(created).value();
  TimingOptions options;
  options.profile = loihi::kSanafeProfile;
  auto timing_or = TimingModel::Create(program, options);
  if (!timing_or.ok()) {
    state.SkipWithError(timing_or.status().ToString().c_str());
    return;
  }
  TimingModel timing = std::move(timing_or).value();
  const std::uint32_t inputs = engine.num_inputs();

  std::vector<std::uint8_t> patterns(std::size_t{kPatterns} * kInputSteps * inputs);
  std::uint64_t x = 1;
  for (auto& b : patterns) b = (Lcg(x) & 1) != 0;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cores;
  for (const auto& c : program.cores) cores.emplace_back(c->id, c->num_compartments);

  std::int64_t inferences = 0;
  for (auto _ : state) {
    const std::uint8_t* pat =
        patterns.data() + std::size_t(inferences % kPatterns) * kInputSteps * inputs;
    for (int s = 1; s <= kSteps; ++s) {
      if (s <= kInputSteps) {
        const std::uint8_t* row = pat + std::size_t(s - 1) * inputs;
        for (std::uint32_t i = 0; i < inputs; ++i) {
          if (row[i]) (void)engine.SendInput(i);
        }
      }
      engine.Step();
      if (cycle) (void)timing.Observe(engine);
    }
    benchmark::DoNotOptimize(engine.output_spike_counts().data());
    for (const auto& [id, n] : cores) (void)engine.ResetCompartments(id, 0, n);
    ++inferences;
  }
  const double inf = static_cast<double>(inferences);
  const CoreCounters total = TotalCounters(engine.counters());
  state.SetItemsProcessed(inferences);
  state.counters["inferences_per_s"] = benchmark::Counter(inf, benchmark::Counter::kIsRate);
  state.counters["spikes_per_inference"] = static_cast<double>(total[Counter::kSpikesOut]) / inf;
  state.counters["synaptic_ops_per_inference"] =
      static_cast<double>(total[Counter::kSynapticOps]) / inf;
  if (cycle) {
    auto per = PerInference(timing.totals(), static_cast<std::uint64_t>(inferences));
    if (per.ok()) {
      state.counters["chip_us_per_inference"] = per->latency_ns.value / 1e3;
      state.counters["messages_per_inference"] = per->messages;
      state.counters["hops_per_inference"] =
          per->hops_east_west + per->hops_north_south + per->hops_inter_chip;
      state.counters["queueing_ns_per_inference"] = per->queueing_delay_ns.value;
    }
    state.counters["timing_bytes"] = static_cast<double>(timing.memory_bytes());
  }
}

void BM_SanLikeInference(benchmark::State& state) {
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  if (!program.ok()) {
    state.SkipWithError(program.status().ToString().c_str());
    return;
  }
  RunInferences(state, *program, state.range(0) == 1);
}
BENCHMARK(BM_SanLikeInference)->Arg(0)->Arg(1);

// The SAN-shaped program with its cores moved apart on the mesh: relay core
// on tile (0,0), the layer cores on tiles (7,0), (0,3), (7,3) and the output
// core on tile (3,2), so every message crosses 3..10 links.
void BM_MeshContention(benchmark::State& state) {
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  if (!program.ok()) {
    state.SkipWithError(program.status().ToString().c_str());
    return;
  }
  const std::uint8_t xy[][2] = {{0, 0}, {7, 0}, {0, 3}, {7, 3}, {3, 2}};
  for (std::size_t k = 0; k < program->cores.size() && k < 5; ++k) {
    program->cores[k]->location = std::make_unique<lnet::CoreLocation>(0, xy[k][0], xy[k][1], 0);
  }
  RunInferences(state, *program, true);
}
BENCHMARK(BM_MeshContention);

}  // namespace
}  // namespace sddpg::runtime

BENCHMARK_MAIN();
