// Event samples (explicit input spikes per step, each sample its own T_s)
// run in the lanes of a BatchEngine, each lane exactly as one Engine driven
// by x86_host::EpochPlan::Run runs that sample: the batched loop that
// runtime::RunEvents (EventRunOptions.batch, `loihi-emu run --events
// --batch N`) and sddpg_loihi.Emulator.run(batch=) share. Functional timing
// only: the cycle-level timing model follows one engine.
//
// Samples of the same T_s go together (one EpochPlan per T_s); which lane a
// sample gets does not change its results, because every lane starts at
// rest (BatchEngine::ResetState before each group). That equals the
// one-at-a-time run when the host resets the chip before every sample
// (SampleStart::kChipReset, RunEvents), or when each sample starts where
// the previous left the chip and every sample but the last ended at rest
// (kAfterPrevious, Emulator.run; checked, Unimplemented otherwise).
#ifndef SDDPG_RUNTIME_EVENT_LANES_H_
#define SDDPG_RUNTIME_EVENT_LANES_H_

#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::runtime {

// A read-out output (OutputPort.readout_scale > 0): the compartment whose
// voltage v is read after every step and its integer units per float unit.
struct ReadoutProbe {
  std::uint32_t core = 0;
  std::uint32_t compartment = 0;
  double scale = 1.0;
};

// The probes of a program whose outputs are all read-outs (one per output,
// in output order), empty for a program of spiking outputs; Unimplemented
// when it mixes the two (the compiler makes all outputs read-outs or none).
StatusOr<std::vector<ReadoutProbe>> ReadoutProbes(const ir::Program& program);

// Where a sample's chip starts.
enum class SampleStart {
  // The host resets the whole chip (ResetState) before every sample.
  kChipReset,
  // Where the previous sample (by index) left it, after the plan's resets.
  kAfterPrevious,
};

struct EventLaneInput {
  // Per sample n: its lengths[n] x num_inputs spikes (0 or 1), row t-1 for
  // the t-th step of the input window; plans holds an EpochPlan (of the
  // run's reset policy) for every lengths[n].
  std::span<const std::span<const std::uint8_t>> samples;
  std::span<const int> lengths;
  const std::map<int, x86_host::EpochPlan>* plans = nullptr;
  std::span<const ReadoutProbe> probes;  // ReadoutProbes(program)
  SampleStart start = SampleStart::kChipReset;
};

// What the run fills. Row r (0-based) of sample n's output window, for
// r < lengths[n], is row row_start[n] + r of `trace` (num_outputs spikes)
// and of `readout_trace` (v / scale per output); `readout` holds per sample
// (num_outputs each) v / scale of its last row (r = lengths[n] - 1). An
// empty span is not recorded; row_start may be empty when both traces are.
struct EventLaneOutput {
  std::span<int> counts;  // samples x num_outputs: spikes over each output window
  std::span<const std::size_t> row_start;
  std::span<std::uint8_t> trace;
  std::span<double> readout_trace;
  std::span<double> readout;
  // Summed over every sample (Run sets them): per core (Program.cores
  // order, core_id set), per Program.layers, and the host's work.
  std::vector<CoreCounters> counters;
  std::vector<std::uint64_t> layer_spikes;
  x86_host::HostWork work;
};

class EventLanes {
 public:
  // A BatchEngine of `lanes` lanes for the program: Unimplemented when the
  // batched engine does not step it (synaptic delays) or steps it slower
  // than one sample at a time (population axons: shared convolutions),
  // otherwise as BatchEngine::Create.
  static StatusOr<EventLanes> Create(const ir::Program& program, std::uint32_t lanes);

  std::uint32_t lanes() const { return engine_.lanes(); }

  // Runs every sample. `between_groups` (may be empty) runs after each
  // group of up to lanes() samples; a non-OK status from it stops the run
  // and is returned (Python's Ctrl-C). Unimplemented (out is then not
  // complete; run the samples one at a time) when with kAfterPrevious a
  // sample other than the last did not end at rest. Other errors (bad
  // sizes, a failing probe, the plan's checks) name the samples.
  Status Run(const EventLaneInput& in, EventLaneOutput& out,
             const std::function<Status()>& between_groups = {});

 private:
  EventLanes(const ir::Program& program, BatchEngine engine);

  const ir::Program* program_;
  BatchEngine engine_;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_EVENT_LANES_H_
