// Strong scaling of the engine (issue 16, docs/PERFORMANCE.md "Scaling"):
// one synthetic program of whole chips (runtime::MultiChipSpec, about 10 %
// of the compartments firing per step) stepped on --threads threads and,
// under mpirun, on several ranks. Rank 0 prints one JSON line: steps/s
// (measured, wall clock over --steps after --warmup), bytes exchanged
// between ranks and gathered to rank 0 per step, engine bytes and resident
// memory per rank. bench/scaling/run.sh runs the matrix and computes the
// efficiency (speed-up / N).
//
//   scaling_bench [--chips C] [--threads T] [--steps S] [--warmup W] [--timing cycle|functional]
//   mpirun -np 2 scaling_bench --chips 8
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"
#include "sddpg/runtime/timing_model.h"
#if SDDPG_HAVE_MPI
#include "sddpg/runtime/mpi_context.h"
#endif

namespace {

using sddpg::runtime::Counter;

std::uint64_t ResidentBytes() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmHWM:") {  // peak resident set
      std::uint64_t kib = 0;
      status >> kib;
      return kib * 1024;
    }
  }
  return 0;
}

int Fail(const std::string& what) {
  std::fprintf(stderr, "scaling_bench: error: %s\n", what.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::shared_ptr<sddpg::runtime::DistributedContext> context = sddpg::runtime::MakeLocalContext();
#if SDDPG_HAVE_MPI
  if (sddpg::runtime::LaunchedByMpiLauncher()) {
    auto mpi = sddpg::runtime::InitMpiContext(&argc, &argv);
    if (!mpi.ok()) return Fail(mpi.status().message());
    context = *mpi;
  }
#endif
  sddpg::runtime::MultiChipShape shape;
  std::uint32_t threads = 1;
  int steps = 200;
  int warmup = 50;
  bool cycle = false;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    const char* value = argv[i + 1];
    if (flag == "--chips") {
      shape.chips = static_cast<std::uint32_t>(std::atoi(value));
    } else if (flag == "--bias-mant") {
      shape.bias_mant = std::atoi(value);
    } else if (flag == "--weight-min") {
      shape.weight_min = std::atoi(value);
    } else if (flag == "--threads") {
      threads = static_cast<std::uint32_t>(std::atoi(value));
    } else if (flag == "--steps") {
      steps = std::atoi(value);
    } else if (flag == "--warmup") {
      warmup = std::atoi(value);
    } else if (flag == "--timing") {
      cycle = std::strcmp(value, "cycle") == 0;
    } else {
      return Fail("unknown option " + flag);
    }
  }
  auto program = sddpg::runtime::MakeSyntheticProgram(sddpg::runtime::MultiChipSpec(shape));
  if (!program.ok()) return Fail(program.status().message());
  sddpg::runtime::EngineOptions options;
  options.threads = threads;
  if (context->size() > 1) options.context = context;
  auto engine = sddpg::runtime::Engine::Create(*program, options);
  if (!engine.ok()) return Fail(engine.status().message());

  const int rank = context->rank();
  const int ranks = context->size();
  double wall_s = 0;
  std::uint64_t spikes = 0;
  if (rank != 0) {
    const auto served = engine->Serve();
    if (!served.ok()) return Fail(served.message());
  } else {
    std::unique_ptr<sddpg::runtime::TimingModel> timing;
    if (cycle) {
      sddpg::runtime::TimingOptions t;
      t.profile = sddpg::loihi::kSanafeProfile;
      // Kapoho Bay holds 2 chips; the 8-chip program is timed on a Nahuku 32
      // board (the timing model refuses a board smaller than the program).
      if (program->geometry && program->geometry->num_chips > 2) {
        auto board = sddpg::loihi::FindBoardProfile("nahuku32");
        if (!board.ok()) return Fail(board.status().message());
        t.board = **board;
      }
      auto created = sddpg::runtime::TimingModel::Create(*program, t);
      if (!created.ok()) return Fail(created.status().message());
      timing = std::make_unique<sddpg::runtime::TimingModel>(std::move(*created));
    }
    for (int s = 0; s < warmup; ++s) engine->Step();
    engine->ResetCounters();
    if (timing && !timing->Rebase(*engine).ok()) return Fail("timing model refused the engine");
    const auto started = std::chrono::steady_clock::now();
    for (int s = 0; s < steps; ++s) {
      engine->Step();
      if (timing) (void)timing->Observe(*engine);
    }
    wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    spikes = sddpg::runtime::TotalCounters(engine->counters())[Counter::kSpikesOut];
    engine->Finish();
  }

  // Every rank's figures to rank 0.
  const sddpg::runtime::DistributionStats d = engine->distribution();
  const std::vector<std::uint64_t> mine = {d.exchange_bytes_sent, d.gather_bytes_sent,
                                           engine->memory_bytes(), ResidentBytes(),
                                           d.cores_on_this_rank};
  std::vector<std::uint64_t> all(rank == 0 ? mine.size() * ranks : 0);
  std::vector<int> count(ranks, static_cast<int>(mine.size()));
  std::vector<int> offset(ranks);
  for (int r = 0; r < ranks; ++r) offset[r] = r * static_cast<int>(mine.size());
  context->Gather64(mine, all, count, offset);
  if (rank == 0) {
    const double total_steps = static_cast<double>(d.steps);
    std::uint64_t exchanged = 0, gathered = 0;
    std::string per_rank;
    for (int r = 0; r < ranks; ++r) {
      const std::uint64_t* f = all.data() + r * mine.size();
      exchanged += f[0];
      gathered += f[1];
      per_rank += std::string(r ? "," : "") + "{\"cores\":" + std::to_string(f[4]) +
                  ",\"engine_MiB\":" + std::to_string(static_cast<double>(f[2]) / (1 << 20)) +
                  ",\"peak_rss_MiB\":" + std::to_string(static_cast<double>(f[3]) / (1 << 20)) +
                  "}";
    }
    std::printf(
        "{\"chips\":%u,\"cores\":%zu,\"threads\":%u,\"ranks\":%d,\"timing\":\"%s\","
        "\"steps\":%d,\"steps_per_s_measured\":%.2f,\"firing_fraction\":%.4f,"
        "\"compartments\":%u,\"spikes_per_step\":%.1f,"
        "\"exchange_bytes_per_step\":%.0f,\"gather_bytes_per_step\":%.0f,\"per_rank\":[%s]}\n",
        shape.chips, program->cores.size(), threads, ranks, cycle ? "cycle" : "functional", steps,
        steps / wall_s, static_cast<double>(spikes) / (steps * engine->num_compartments()),
        engine->num_compartments(), static_cast<double>(spikes) / steps, exchanged / total_steps,
        gathered / total_steps, per_rank.c_str());
  }
#if SDDPG_HAVE_MPI
  engine = sddpg::StatusOr<sddpg::runtime::Engine>(sddpg::InternalError("released"));
  if (ranks > 1 || sddpg::runtime::LaunchedByMpiLauncher()) sddpg::runtime::FinalizeMpi();
#endif
  return 0;
}
