// The DDPG actor (ddpg.pt: 22-256-256-256-2, ReLU, sigmoid) on this machine's
// CPU, single thread, one inference at a time and in batches: our side of the
// paper's CPU row (6598 inferences/s on a Xeon E5-1660). docs/PERFORMANCE.md.
#include <cstdlib>
#include <filesystem>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "sddpg/fidelity/ann_executor.h"
#include "sddpg/formats/checkpoint.h"

namespace {

sddpg::fidelity::AnnExecutor* Ddpg() {
  static auto executor = []() -> sddpg::StatusOr<sddpg::fidelity::AnnExecutor> {
    const char* env = std::getenv("SDDPG_REFERENCE_DIR");
    const std::filesystem::path dir = env ? env : SDDPG_REFERENCE_DIR;
    auto model = sddpg::formats::LoadActorCheckpoint({(dir / "ddpg.pt").string()});
    if (!model.ok()) return model.status();
    return sddpg::fidelity::AnnExecutor::Create(std::get<sddpg::ir::AnnModel>(*model));
  }();
  return executor.ok() ? &*executor : nullptr;
}

void BM_DdpgActor(benchmark::State& state) {
  sddpg::fidelity::AnnExecutor* ann = Ddpg();
  if (ann == nullptr) {
    state.SkipWithError("ddpg.pt not found (SDDPG_REFERENCE_DIR)");
    return;
  }
  const int batch = static_cast<int>(state.range(0));
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> inputs(static_cast<std::size_t>(batch) * 22), outputs(2 * batch);
  for (float& x : inputs) x = u(rng);
  for (auto _ : state) {
    const auto status =
        batch == 1 ? ann->Run(inputs, outputs) : ann->RunBatch(inputs, batch, outputs);
    benchmark::DoNotOptimize(outputs.data());
    if (!status.ok()) state.SkipWithError("run failed");
  }
  state.counters["inferences_per_s"] =
      benchmark::Counter(batch, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DdpgActor)->Arg(1)->Arg(16)->Arg(256);

}  // namespace

BENCHMARK_MAIN();
