// loihi-emu's scale-out options, kept apart from the rest of the tool: the
// --threads option, and the launch under mpirun (MPI_Init when the process
// was started by Open MPI's launcher, the follower loop of ranks > 0, and
// the error path that ends every rank). DESIGN.md: `--threads N`;
// `mpirun -np N loihi-emu run ...` with the same arguments, identical
// outputs, rank 0 writes them.
#ifndef SDDPG_RUNTIME_EMU_SCALE_CLI_H_
#define SDDPG_RUNTIME_EMU_SCALE_CLI_H_

#include <cstdint>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "sddpg/base/status.h"
#include "sddpg/runtime/distributed_context.h"
#include "sddpg/runtime/engine.h"

namespace sddpg::runtime {

struct ScaleArgs {
  std::uint32_t threads = 1;
};

void AddScaleOptions(CLI::App* run, ScaleArgs* args);

// The process's place in a run: rank 0 of 1 unless launched by mpirun in a
// build with MPI. Create once at the top of main, before parsing (MPI_Init
// may rewrite argv); its destructor finalises MPI. `tool` names the program
// in the message rank 0 prints when the run is stopped from outside (a rank
// was killed): "TOOL: error: the run was stopped ...". nav-eval and sddpgc
// verify start one too, to spread their episodes / inferences over ranks.
class ScaleSession {
 public:
  static StatusOr<std::unique_ptr<ScaleSession>> Start(int* argc, char*** argv,
                                                       const std::string& tool = "loihi-emu run");
  ~ScaleSession();

  int rank() const { return context_->rank(); }
  int ranks() const { return context_->size(); }
  const std::shared_ptr<DistributedContext>& context() const { return context_; }

  // The engine options every rank must use alike.
  EngineOptions Engine(const ScaleArgs& args) const;

  // Ranks > 0: reads `program_path`, creates the engine and follows rank 0
  // until it finishes. Writes nothing.
  Status Follow(const std::string& program_path, const ScaleArgs& args) const;

  // Ends every rank after an error on this one (MPI_Abort), or returns
  // `exit_code` when there is only one.
  [[noreturn]] void AbortAll(int exit_code) const;

 private:
  explicit ScaleSession(std::shared_ptr<DistributedContext> context, bool mpi)
      : context_(std::move(context)), mpi_(mpi) {}
  std::shared_ptr<DistributedContext> context_;
  bool mpi_ = false;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_EMU_SCALE_CLI_H_
