// Many inferences of the controller at once, on a BatchEngine: the same
// results as one Controller running them in order (Act on each row of
// probabilities, or ActOnSpikes on each spike window), for throughput
// (`loihi-emu run` on a recorded trace, verify, sweeps).
//
// Why lanes may run in parallel at all: Controller runs its inferences back
// to back on one engine, so inference n starts from the state inference n-1
// left. When that state is the engine's rest state (every compartment zero,
// nothing in flight: BatchEngine::LaneAtRest), inference n runs exactly as on
// a fresh engine, and so does its lane. The compiled staggered reset plan
// clears every layer after its window, so SDDPG programs end every epoch at
// rest; the run checks it for every lane and, if some inference does not,
// reports Unimplemented (nothing is returned) so the caller runs the
// ordinary sequential path instead.
//
// The host side stays sequential and identical: one Poisson encoder (seed,
// rates) encodes the inferences in order, ahead of the lanes; one decoder
// (noise seed) decodes them in order.
#ifndef SDDPG_RUNTIME_BATCH_CONTROLLER_H_
#define SDDPG_RUNTIME_BATCH_CONTROLLER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::runtime {

struct BatchedRun {
  std::vector<ActResult> results;           // per inference, in order
  std::vector<std::uint64_t> layer_spikes;  // inferences x num_layers (if asked)
  std::vector<CoreCounters> counters;       // per core, summed over the run
  x86_host::HostWork host_work;             // summed over the run
};

struct BatchRunOptions {
  std::uint32_t lanes = 64;   // inferences stepped together
  bool layer_spikes = false;  // fill BatchedRun.layer_spikes
};

// Why `config` cannot run batched (empty when it can): cycle timing (the
// timing model follows one engine), reset policy none (inferences do not
// end at rest), several threads or ranks.
std::string BatchIneligibility(const ControllerConfig& config);

// Runs the inferences of `probabilities` (inferences x num_inputs, as Act
// takes them) or, when it is empty, of `spikes` (inferences x T x
// num_inputs, as ActOnSpikes takes them). Unimplemented when
// BatchIneligibility says so or an inference did not end at rest;
// InvalidArgument for inputs of the wrong size; otherwise what Create would
// return for the program and config.
StatusOr<BatchedRun> RunControllerBatched(const ir::Program& program,
                                          const ControllerConfig& config,
                                          std::span<const float> probabilities,
                                          std::span<const std::uint8_t> spikes,
                                          const BatchRunOptions& options = {});

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_BATCH_CONTROLLER_H_
