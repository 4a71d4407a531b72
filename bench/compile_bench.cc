// Compile-time benchmarks: the reference SAN (target < 50 ms) and synthetic
// feed-forward SANs of 10^5, 10^6 and 10^7 synapses, to show that time and
// peak memory grow about linearly. Results: docs/PERFORMANCE.md.
#include <sys/resource.h>

#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/formats/sddpg_checkpoint.h"

namespace {

using sddpg::ir::SanLayer;
using sddpg::ir::SanModel;

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux reports KiB
}

// 24 inputs, then `layers` layers of 316 neurons, then 2 outputs: each layer
// after the first adds 316 x 316 ~ 10^5 synapses, so 2, 10 and 100 layers
// give about 10^5, 10^6 and 10^7.
SanModel Synthetic(int layers) {
  constexpr int kWidth = 316;
  std::mt19937 rng(42);
  std::normal_distribution<float> normal(0.0f, 0.1f);
  SanModel model;
  model.num_inputs = 24;
  int inputs = 24;
  for (int k = 0; k <= layers; ++k) {
    const int outputs = k == layers ? 2 : kWidth;
    SanLayer layer;
    layer.dense.name = "layer" + std::to_string(k);
    layer.dense.inputs = inputs;
    layer.dense.outputs = outputs;
    layer.dense.weights.resize(static_cast<std::size_t>(inputs) * outputs);
    layer.dense.bias.resize(outputs);
    for (float& w : layer.dense.weights) w = normal(rng);
    for (float& b : layer.dense.bias) b = normal(rng);
    model.layers.push_back(std::move(layer));
    inputs = outputs;
  }
  return model;
}

std::int64_t Synapses(const SanModel& model) {
  std::int64_t n = 0;
  for (const SanLayer& l : model.layers) n += static_cast<std::int64_t>(l.dense.weights.size());
  return n;
}

void BM_CompileReferenceSan(benchmark::State& state) {
  const char* env = std::getenv("SDDPG_REFERENCE_DIR");
  const std::filesystem::path dir = env ? env : SDDPG_REFERENCE_DIR;
  auto model = sddpg::formats::ReadSddpgCheckpoint((dir / "sddpg_bw_5_weights.p").string(),
                                                   (dir / "sddpg_bw_5_bias.p").string());
  if (!model.ok()) {
    state.SkipWithError(("reference checkpoint not found: " + model.status().message()).c_str());
    return;
  }
  sddpg::compiler::CompileOptions options;
  options.placement = static_cast<sddpg::compiler::Placement>(state.range(0));
  for (auto _ : state) {
    auto result = sddpg::compiler::Compile(*model, options);
    if (!result.ok()) state.SkipWithError(result.status().message().c_str());
    benchmark::DoNotOptimize(result);
  }
  state.SetLabel(std::string(sddpg::compiler::PlacementName(options.placement)));
}
BENCHMARK(BM_CompileReferenceSan)
    ->Arg(static_cast<int>(sddpg::compiler::Placement::kPack))
    ->Arg(static_cast<int>(sddpg::compiler::Placement::kReference))
    ->Unit(benchmark::kMillisecond);

void BM_CompileSynthetic(benchmark::State& state) {
  const SanModel model = Synthetic(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto result = sddpg::compiler::Compile(model, {});
    if (!result.ok()) state.SkipWithError(result.status().message().c_str());
    benchmark::DoNotOptimize(result);
  }
  const double synapses = static_cast<double>(Synapses(model));
  state.counters["synapses"] = synapses;
  state.counters["synapses_per_s"] =
      benchmark::Counter(synapses, benchmark::Counter::kIsIterationInvariantRate);
  // ru_maxrss only grows; the sizes run in increasing order, so this is the
  // peak of the largest size so far (model + compiled program + compiler).
  state.counters["peak_rss_MiB"] = PeakRssMiB();
}
BENCHMARK(BM_CompileSynthetic)->Arg(2)->Arg(10)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
