// Functional engine throughput (Google Benchmark; Release builds, one core).
//
//  BM_SanLikeInference  one inference of a synthetic program shaped like the
//                       compiled reference SAN at T = 5: 24 relays, layers
//                       256-256-256-2 on 4 cores, dense lists, a 10-step epoch
//                       with inputs firing with p = 0.5 at steps 1..5 and a
//                       reset of every compartment after the epoch. Reports
//                       inferences/s, synaptic ops/s and the per-inference load
//                       (/0: AVX-512 kernel when available, /1: AVX2, /2: portable).
//  BM_RooflineInt32Rows the same accumulation the engine does per message
//                       (a 256-wide row of pre-shifted int32 weights into int32
//                       accumulators), with no engine around it: the ceiling
//                       for the engine's data layout.
//  BM_RooflineInt8Rows  the fastest plain accumulation this machine allows:
//                       256-wide int8 weight rows into int16 accumulators.
// Both roofline kernels are multi-versioned (AVX-512 / AVX2 / baseline) like
// the engine's delivery loop, so the comparison is like for like.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"

namespace sddpg::runtime {
namespace {

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define BENCH_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#define BENCH_CLONES_BW __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define BENCH_CLONES
#define BENCH_CLONES_BW
#endif

constexpr int kSteps = 10;
constexpr int kInputSteps = 5;
constexpr int kPatterns = 256;

std::uint64_t Lcg(std::uint64_t& x) {
  x = x * 6364136223846793005ull + 1442695040888963407ull;
  return x >> 11;
}

// Arg 0: default kernel selection (AVX-512 here); 1: the AVX2 kernel a machine
// without AVX-512 would run; 2: the portable kernel (no intrinsics).
void BM_SanLikeInference(benchmark::State& state) {
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  if (!program.ok()) {
    state.SkipWithError(program.status().ToString().c_str());
    return;
  }
  EngineOptions options;
  options.simd_path = static_cast<SimdPath>(state.range(0));
  auto created = Engine::Create(*program, options);
  if (!created.ok()) {
    state.SkipWithError(created.status().ToString().c_str());
    return;
  }
  Engine engine = std::move(created).value();
  const std::uint32_t inputs = engine.num_inputs();

  // Pre-drawn input spikes: pattern x step x input, p = 0.5.
  std::vector<std::uint8_t> patterns(std::size_t{kPatterns} * kInputSteps * inputs);
  std::uint64_t x = 1;
  for (auto& b : patterns) b = (Lcg(x) & 1) != 0;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cores;  // (id, compartments)
  for (const auto& c : program->cores) cores.emplace_back(c->id, c->num_compartments);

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
    }
    benchmark::DoNotOptimize(engine.output_spike_counts().data());
    for (const auto& [id, n] : cores) (void)engine.ResetCompartments(id, 0, n);
    ++inferences;
  }
  const CoreCounters total = TotalCounters(engine.counters());
  const double inf = static_cast<double>(inferences);
  state.SetItemsProcessed(inferences);
  state.counters["inferences_per_s"] = benchmark::Counter(inf, benchmark::Counter::kIsRate);
  state.counters["synaptic_ops_per_s"] = benchmark::Counter(
      static_cast<double>(total[Counter::kSynapticOps]), benchmark::Counter::kIsRate);
  state.counters["spikes_per_inference"] = static_cast<double>(total[Counter::kSpikesOut]) / inf;
  state.counters["synaptic_ops_per_inference"] =
      static_cast<double>(total[Counter::kSynapticOps]) / inf;
  state.counters["engine_bytes"] = static_cast<double>(engine.memory_bytes());
}
BENCHMARK(BM_SanLikeInference)->Arg(0)->Arg(1)->Arg(2);

// The same inferences through the batched engine (batch_engine.h): B lanes
// of the same program stepped together, each lane its own inference (its own
// input pattern, the same epoch and reset as above). Arg 0: lanes; arg 1:
// the SimdPath as above. inferences_per_s counts every lane's inference.
void BM_SanBatchInference(benchmark::State& state) {
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  if (!program.ok()) {
    state.SkipWithError(program.status().ToString().c_str());
    return;
  }
  const auto lanes = static_cast<std::uint32_t>(state.range(0));
  EngineOptions options;
  options.simd_path = static_cast<SimdPath>(state.range(1));
  auto created = BatchEngine::Create(*program, lanes, options);
  if (!created.ok()) {
    state.SkipWithError(created.status().ToString().c_str());
    return;
  }
  BatchEngine engine = std::move(created).value();
  const std::uint32_t inputs = engine.num_inputs();
  std::vector<std::uint8_t> patterns(std::size_t{kPatterns} * kInputSteps * inputs);
  std::uint64_t x = 1;
  for (auto& b : patterns) b = (Lcg(x) & 1) != 0;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cores;
  for (const auto& c : program->cores) cores.emplace_back(c->id, c->num_compartments);

  std::int64_t inferences = 0;
  for (auto _ : state) {
    for (int s = 1; s <= kSteps; ++s) {
      if (s <= kInputSteps) {
        for (std::uint32_t b = 0; b < lanes; ++b) {
          const std::uint8_t* row =
              patterns.data() + std::size_t((inferences + b) % kPatterns) * kInputSteps * inputs +
              std::size_t(s - 1) * inputs;
          for (std::uint32_t i = 0; i < inputs; ++i) {
            if (row[i]) (void)engine.SendInput(b, i);
          }
        }
      }
      engine.Step();
    }
    benchmark::DoNotOptimize(engine.output_spike_counts(0).data());
    for (const auto& [id, n] : cores) (void)engine.ResetCompartmentsAllLanes(id, 0, n);
    inferences += lanes;
  }
  CoreCounters total;
  std::vector<CoreCounters> lane(engine.num_cores());
  for (std::uint32_t b = 0; b < lanes; ++b) {
    engine.LaneCounters(b, lane);
    total += TotalCounters(lane);
  }
  const double inf = static_cast<double>(inferences);
  state.SetItemsProcessed(inferences);
  state.counters["inferences_per_s"] = benchmark::Counter(inf, benchmark::Counter::kIsRate);
  state.counters["synaptic_ops_per_s"] = benchmark::Counter(
      static_cast<double>(total[Counter::kSynapticOps]), benchmark::Counter::kIsRate);
  state.counters["spikes_per_inference"] = static_cast<double>(total[Counter::kSpikesOut]) / inf;
  state.counters["synaptic_ops_per_inference"] =
      static_cast<double>(total[Counter::kSynapticOps]) / inf;
  state.counters["engine_bytes"] = static_cast<double>(engine.memory_bytes());
}
BENCHMARK(BM_SanBatchInference)
    ->ArgNames({"lanes", "simd"})
    ->Args({32, 0})
    ->Args({64, 0})
    ->Args({128, 0})
    ->Args({64, 1})
    ->Args({64, 2});

constexpr int kRowWidth = 256;
constexpr int kRows = 256;

typedef std::int32_t I32x16 __attribute__((vector_size(64)));
typedef std::int16_t I16x32 __attribute__((vector_size(64)));
typedef std::int8_t I8x32 __attribute__((vector_size(32)));

BENCH_CLONES
void AccumulateInt32(const std::int32_t* __restrict w, const std::uint16_t* rows, int n,
                     std::int32_t* __restrict acc) {
  for (int r = 0; r < n; ++r) {
    const std::int32_t* __restrict row = w + std::size_t{rows[r]} * kRowWidth;
    for (int i = 0; i < kRowWidth; i += 16) {
      I32x16 a;
      I32x16 b;
      std::memcpy(&a, acc + i, sizeof(a));
      std::memcpy(&b, row + i, sizeof(b));
      a += b;
      std::memcpy(acc + i, &a, sizeof(a));
    }
  }
}

BENCH_CLONES_BW
void AccumulateInt8(const std::int8_t* __restrict w, const std::uint16_t* rows, int n,
                    std::int16_t* __restrict acc) {
  for (int r = 0; r < n; ++r) {
    const std::int8_t* __restrict row = w + std::size_t{rows[r]} * kRowWidth;
    for (int i = 0; i < kRowWidth; i += 32) {
      I16x32 a;
      I8x32 b;
      std::memcpy(&a, acc + i, sizeof(a));
      std::memcpy(&b, row + i, sizeof(b));
      a += __builtin_convertvector(b, I16x32);
      std::memcpy(acc + i, &a, sizeof(a));
    }
  }
}

// Row order as the engine sees it: a random sequence of the layer's rows.
std::vector<std::uint16_t> RowSequence() {
  std::vector<std::uint16_t> seq(4096);
  std::uint64_t x = 7;
  for (auto& r : seq) r = static_cast<std::uint16_t>(Lcg(x) % kRows);
  return seq;
}

void BM_RooflineInt32Rows(benchmark::State& state) {
  std::vector<std::int32_t> w(std::size_t{kRows} * kRowWidth);
  std::uint64_t x = 3;
  for (auto& v : w) v = static_cast<std::int32_t>(Lcg(x) % 511) - 255;
  std::vector<std::int32_t> acc(kRowWidth, 0);
  const auto seq = RowSequence();
  for (auto _ : state) {
    AccumulateInt32(w.data(), seq.data(), static_cast<int>(seq.size()), acc.data());
    benchmark::DoNotOptimize(acc.data());
    benchmark::ClobberMemory();
  }
  state.counters["synaptic_ops_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * seq.size() * kRowWidth,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RooflineInt32Rows);

void BM_RooflineInt8Rows(benchmark::State& state) {
  std::vector<std::int8_t> w(std::size_t{kRows} * kRowWidth);
  std::uint64_t x = 3;
  for (auto& v : w) v = static_cast<std::int8_t>(static_cast<int>(Lcg(x) % 255) - 127);
  std::vector<std::int16_t> acc(kRowWidth, 0);
  const auto seq = RowSequence();
  for (auto _ : state) {
    AccumulateInt8(w.data(), seq.data(), static_cast<int>(seq.size()), acc.data());
    benchmark::DoNotOptimize(acc.data());
    benchmark::ClobberMemory();
  }
  state.counters["synaptic_ops_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * seq.size() * kRowWidth,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RooflineInt8Rows);

}  // namespace
}  // namespace sddpg::runtime

BENCHMARK_MAIN();
