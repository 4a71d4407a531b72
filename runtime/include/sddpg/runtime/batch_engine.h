// The batched engine: B independent inferences ("lanes") of one program
// advanced together, for throughput (verify, sweeps, many recorded robot
// states) where the single-stream Engine serves one robot in real time.
//
// Every lane behaves exactly like its own Engine created from the same
// program and options and driven by the same calls (host input, Step,
// resets): outputs, layer counts, compartment states and per-core counters
// are bit-identical, lane by lane (tests/batch_engine_test.cc checks it for
// both arithmetic modes and every delivery kernel).
//
// How it gets its speed: the state is lane-minor (compartment c of lane b at
// c * padded_lanes() + b), so
// - the update runs one profile over a run of compartments times all lanes
//   (long vectorised loops, the profile loop-invariant);
// - a compartment's spike is one lane mask, and delivery adds each weight of
//   its dense row, broadcast, into the target's accumulators of all lanes
//   under that mask: the row is loaded once for all B inferences, and the
//   per-message bookkeeping (filing, counters) is paid once per source and
//   step instead of once per source, step and inference;
// - per-lane counters are vector sums over lanes.
// Steps all lanes at once on the calling thread (EngineOptions.threads and
// .context must be 1 and null: the lanes already fill the vectors); several
// BatchEngines can run on several threads.
#ifndef SDDPG_RUNTIME_BATCH_ENGINE_H_
#define SDDPG_RUNTIME_BATCH_ENGINE_H_

#include <cstdint>
#include <memory>
#include <span>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/engine.h"

namespace sddpg::runtime {

class BatchEngine {
 public:
  // Lanes: 1 .. kMaxLanes. Validates the program as Engine::Create does
  // (same codes and messages); InvalidArgument for threads != 1 or a
  // context.
  static constexpr std::uint32_t kMaxLanes = 4096;
  static StatusOr<BatchEngine> Create(const ir::Program& program, std::uint32_t lanes,
                                      const EngineOptions& options = {});

  BatchEngine(BatchEngine&&) noexcept;
  BatchEngine& operator=(BatchEngine&&) noexcept;
  ~BatchEngine();

  std::uint32_t lanes() const;
  // lanes() rounded up to the vector width (the extra lanes idle at zero).
  std::uint32_t padded_lanes() const;

  // Host input of one lane, as Engine's (same checks, codes and messages;
  // the per-step host queue capacity holds per lane). InvalidArgument for a
  // lane >= lanes().
  Status SendInput(std::uint32_t lane, std::uint32_t input_index);
  Status SendHostSpike(std::uint32_t lane, std::uint32_t core_id, std::uint32_t axon);
  Status SendToAxon(std::uint32_t lane, std::uint32_t chip, std::uint32_t core_id,
                    std::uint32_t axon);

  // One timestep of every lane. No allocation, no checks.
  void Step();
  std::uint32_t current_step() const;  // the same for all lanes

  // Per lane, as Engine's.
  std::span<const std::uint64_t> output_spike_counts(std::uint32_t lane) const;
  std::span<const std::uint8_t> last_step_output_spikes(std::uint32_t lane) const;
  std::span<const std::uint64_t> layer_spike_counts(std::uint32_t lane) const;
  // Adds 1 to counts[c * lanes() + b] for every compartment c (the global
  // index Engine::Address numbers) that spiked at the last step in lane b:
  // `counts` holds num_compartments() x lanes() values. Per-neuron spike
  // counts (sddpgc verify compares every neuron), which the engine itself
  // keeps per layer only; lane b's are what Engine::last_step_spikes lists.
  void AddLastStepSpikes(std::span<std::uint32_t> counts) const;
  void ClearOutputCounts();  // all lanes
  void ClearLayerCounts();   // all lanes

  // Hard reset of compartments first..first+count-1 of a core in one lane,
  // or in every lane (as one ResetCompartments call per lane: each lane
  // counts compartments_reset). Same checks as Engine's.
  Status ResetCompartments(std::uint32_t lane, std::uint32_t core_id, std::uint32_t first,
                           std::uint32_t count);
  Status ResetCompartmentsAllLanes(std::uint32_t core_id, std::uint32_t first, std::uint32_t count);
  // Every lane back to the state after Create (counters included).
  void ResetState();

  // True when the lane's state is what Create left: every u, v, refractory
  // counter and accumulator zero and no message or host spike in flight. A
  // lane at rest continues exactly as a fresh engine would (only the step
  // number, which no result depends on, differs), which is how a run of
  // consecutive inferences can be split into lanes (BatchController).
  bool LaneAtRest(std::uint32_t lane) const;

  StatusOr<loihi::CompartmentState> compartment_state(std::uint32_t lane, std::uint32_t core_id,
                                                      std::uint32_t compartment) const;

  // The lane's per-core counters (Program.cores order) into `out`
  // (num_cores() entries), as Engine::counters() would read.
  void LaneCounters(std::uint32_t lane, std::span<CoreCounters> out) const;
  void ResetCounters();  // all lanes

  std::uint32_t num_cores() const;
  std::uint32_t num_compartments() const;
  std::uint32_t num_inputs() const;
  std::uint32_t num_outputs() const;
  std::uint32_t num_layers() const;
  std::size_t memory_bytes() const;

  struct State;

 private:
  explicit BatchEngine(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_BATCH_ENGINE_H_
