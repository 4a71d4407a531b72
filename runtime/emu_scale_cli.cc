#include "sddpg/runtime/emu_scale_cli.h"

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "sddpg/formats/lnet.h"
#if SDDPG_HAVE_MPI
#include "sddpg/runtime/mpi_context.h"
#endif

namespace sddpg::runtime {
namespace {

#if SDDPG_HAVE_MPI
// What rank 0 prints when it is stopped, made before the handler is set
// (a signal handler may only write).
char g_stopped_message[256];
std::size_t g_stopped_length = 0;

// mpirun ends the other ranks with SIGTERM when one dies; rank 0 then says
// why before it goes. Outputs are only written (temp file + rename) after a
// whole run succeeded, so none is left half-written.
void OnTerminate(int) {
  [[maybe_unused]] const ssize_t n = write(STDERR_FILENO, g_stopped_message, g_stopped_length);
  _exit(1);
}
#endif

}  // namespace

void AddScaleOptions(CLI::App* run, ScaleArgs* args) {
  run->add_option("--threads", args->threads,
                  "Threads that step the chip's cores (shared out by cost; outputs, counters "
                  "and reports identical for every value). Under `mpirun -np N` each rank runs "
                  "this many threads over its share of the chips")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
}

StatusOr<std::unique_ptr<ScaleSession>> ScaleSession::Start(int* argc, char*** argv,
                                                            const std::string& tool) {
#if SDDPG_HAVE_MPI
  if (LaunchedByMpiLauncher()) {
    ASSIGN_OR_RETURN(std::shared_ptr<DistributedContext> context, InitMpiContext(argc, argv));
    const int written = std::snprintf(
        g_stopped_message, sizeof(g_stopped_message),
        "%s: error: the run was stopped before it finished (another MPI rank ended or was "
        "killed); no output file was written\n",
        tool.c_str());
    g_stopped_length = std::min<std::size_t>(written > 0 ? static_cast<std::size_t>(written) : 0,
                                             sizeof(g_stopped_message) - 1);
    if (context->rank() == 0) std::signal(SIGTERM, OnTerminate);
    return std::unique_ptr<ScaleSession>(new ScaleSession(std::move(context), true));
  }
#else
  (void)argc;
  (void)argv;
  if (std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr &&
      std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) > 1) {
    return InvalidArgumentError("started by mpirun, but this " + tool +
                                " was built without MPI (configure with Open MPI installed: "
                                "libopenmpi-dev)");
  }
#endif
  return std::unique_ptr<ScaleSession>(new ScaleSession(MakeLocalContext(), false));
}

ScaleSession::~ScaleSession() {
#if SDDPG_HAVE_MPI
  if (mpi_) FinalizeMpi();
#endif
}

EngineOptions ScaleSession::Engine(const ScaleArgs& args) const {
  EngineOptions options;
  options.threads = args.threads;
  if (ranks() > 1) options.context = context_;
  return options;
}

Status ScaleSession::Follow(const std::string& program_path, const ScaleArgs& args) const {
  // The program is released once the engine is built: a follower serves
  // with its engine's tables alone.
  auto created = [&]() -> StatusOr<runtime::Engine> {
    ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(program_path));
    return runtime::Engine::Create(program, Engine(args));
  }();
  if (!created.ok()) return created.status();
  return created->Serve();
}

void ScaleSession::AbortAll(int exit_code) const {
#if SDDPG_HAVE_MPI
  if (mpi_ && ranks() > 1) AbortMpi(exit_code);
#endif
  std::exit(exit_code);
}

}  // namespace sddpg::runtime
