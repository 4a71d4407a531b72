// The functional emulator of a compiled lnet Program: bit-exact compartment
// arithmetic (loihi_model/arithmetic.h, never re-implemented here), spike
// delivery through the compiled axon tables and synapse lists, and per-core
// event counters (counters.h). It models WHAT the chip computes, not WHEN:
// a cycle-level timing model is a separate layer that reads the same
// counters and per-step spike lists (gem5's functional / timing split), and
// running the functional engine alone changes no timing state.
//
// Like TFLite Micro's MicroInterpreter, Create() validates and prepares
// everything once; Step() then neither allocates nor re-checks, makes no
// virtual calls, and touches only flat structure-of-arrays state: all cores'
// compartments (u, v, refractory, q, profile) and input axons are flattened
// into global arrays with a per-core slice table (nengo-loihi style). Each
// Engine is independent (call one engine's methods from one thread at a
// time); EngineOptions.threads makes one engine step its cores on several
// threads, and EngineOptions.context spreads them over MPI ranks, with
// results identical to one thread (partition.h, distributed_context.h).
//
// Source layout: engine.cc (this API), delivery_planner.cc (Create's
// tables), engine_step.cc (the step), engine_distribution.cc (threads and
// ranks), kernels/ (the delivery kernels, Highway), engine_state.h (the
// state they share).
//
// ---------------------------------------------------------------- timesteps
//
// Steps are numbered 1, 2, ...; current_step() is the number of the last step
// run (0 after Create or ResetState). Step() runs step s = current_step() + 1
// on every core in LOIHI.md order:
//
//   (1) deliver: every message sent at step s-1 (by a compartment's output
//       axons, or by the host) adds SynapticInput(weight, weight_exp) for each
//       synapse of its target input axon's list to that compartment's q;
//   (2) update: every compartment runs loihi::StepCompartment(q, profile) and
//       q is cleared;
//   (3) emit: each spiking compartment queues one message per output-axon
//       entry for delivery at step s+1; output-port and layer spikes are
//       counted; finally the host spikes sent at step s join that queue.
//
// Host spikes (SendInput, SendToAxon, SendHostSpike) are "sent at step s"
// when they are queued before the Step() call that runs step s, i.e. while
// current_step() == s - 1. They behave exactly like a spike a compartment
// emitted at step s: delivered in step s+1's phase (1).
//
//   current_step():     0              1              2
//   host:         Send(x)  Step()  ...   Step()  ...  Step()
//                          |step 1       |step 2      |step 3
//                          | x queued    | x delivered|
//                          | for step 2  | relay fires|
//
// So a relay compartment (dU = dV = 4095, weight 120, vth_mant 60) fed by a
// host spike sent at step s spikes at step s+1, and a network with a relay
// and 4 layers whose inputs are sent at steps 1..T counts outputs at
// 6..T+5 (lnet EpochSchedule). A host loop over one epoch reads:
//
//   for (s = 1; s <= epoch_length; ++s) {
//     if (s in input_window) SendInput(i) for each input i that fires;
//     SendToAxon(...) for each bias train whose window contains s;
//     Step();                       // now current_step() == s
//     if (s in output_window) read last_step_output_spikes();
//     ResetCompartments(...) for each ResetAction with step == s;
//   }
//
// ---------------------------------------------------------------- choices
//
// - The dendritic accumulator is summed modulo 2^32 (in units of 2^6: every
//   SynapticInput is a multiple of the 6-bit alignment, so weights are kept
//   as int16 and delivery reads half the bytes) and wrapped to 21 bits + sign
//   by StepCompartment: wrapping is modular, so the result equals wrapping
//   the exact sum (arithmetic.h WrapSigned).
// - A compartment update is "active" when, before it, the accumulated q
//   (after the 21-bit wrap), u, v, the refractory counter or the profile's
//   bias is non-zero; otherwise it is "inactive": StepCompartment would leave
//   the all-zero state unchanged and cannot spike (vth >= 0, vmin <= 0 <=
//   vmax). The engine therefore skips a whole core whose previous update was
//   all inactive and that received no message this step, and only counts its
//   compartments as inactive updates.
// - Delivery is bucketed per step, not run message by message: every
//   synapse list becomes (at Create) a zero-padded dense row over its target
//   slice, unless that row would be over 4x the list's length (then it stays
//   a scalar scatter); lists into the same row range form a group, and all of
//   a step's messages into one group are summed in one pass over q. A
//   compartment's lists into one group (the compiler's excitatory and
//   inhibitory halves) are pre-summed into one row. Since q is summed modulo
//   2^32, none of this changes a result or a counter. On one thread (and one
//   rank) the emit phase files each spike's dense messages straight into its
//   groups' buckets, run by run of compartments that share their groups, and
//   their counters wait per group until the delivery of the next step adds
//   them (counters change at delivery, as with several threads).
// - With nengo-loihi arithmetic a group's rows are summed in 16-bit lanes
//   and added to q once per block: its update wraps (q << 6) to 22 bits,
//   which depends on q modulo 2^16 alone, so q is exact where it is read
//   (Lava's int32 arithmetic reads all of q and keeps the 32-bit sums).
// - Scattered (sparse) lists are stored compactly (16-bit words, laid out
//   by target core in the order the step emits them, in 2 MiB pages where
//   the kernel allows), and a step's sparse messages are delivered
//   together: blocked by target core (one core's q stays in cache), each
//   list prefetched a few messages ahead; the emit phase of one share files
//   them as jobs. Neither the order nor the layout changes q or a counter.
// - Synaptic delays (lnet schema 4, Core.synapse_delay): a core with delays
//   keeps a ring of (largest delay + 1) dendritic accumulators per
//   compartment; a synapse with delay d delivered in step s's phase (1) adds
//   to the slot of step s + d, which that step's update adds to q. Its lists
//   are delivered synapse by synapse (like a scatter); cores without delays
//   take exactly the path above. A core with delayed input pending is never
//   skipped as idle; ResetCompartments and ResetState clear the ring of what
//   they reset. A delayed op counts as one synaptic op, like an undelayed one
//   (an assumption: LOIHI.md has no cost for the ring). BatchEngine refuses
//   programs with delays.
// - Routing is XY dimension ordered between tile coordinates: |dx|
//   east-west hops then |dy| north-south hops; a message to a core of the
//   same tile (including its own core) counts one messages_within_tile and no
//   hop. A message to another chip counts one inter-chip hop plus the |dx| +
//   |dy| hops between the two tile coordinates (a simplification: the real
//   path would run to the chip's edge and back in). Host spikes count no hops
//   (the x86-to-core path is the host model's business). Hop totals are
//   precomputed per compartment at Create, not per spike.

#ifndef SDDPG_RUNTIME_ENGINE_H_
#define SDDPG_RUNTIME_ENGINE_H_

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/distributed_context.h"

namespace sddpg::runtime {

// Which delivery kernel to run, chosen at run time from what the CPU has (the
// default build runs on any x86-64 or aarch64). The kernels are written once
// with Highway and compiled for every SIMD target of the architecture
// (x86-64: AVX3 = AVX-512, AVX2, SSE4; aarch64: SVE2_128, SVE_256, SVE2,
// SVE, NEON; both: SCALAR). The results are identical; the choices exist so
// tests can check that and users can rule a path out.
enum class SimdPath : std::uint8_t {
  kAuto = 0,      // the best target the CPU runs (AVX-512 / SVE where present)
  kAvx2 = 1,      // at most fixed 256-bit vectors: AVX2 on x86 (as on a
                  // machine without AVX-512), NEON on Arm (as without SVE)
  kPortable = 2,  // Highway's SCALAR target: plain C++, one lane at a time
};

struct EngineOptions {
  // Whose compartment arithmetic the update follows (loihi::ArithmeticMode:
  // nengo-loihi, the default, or Lava's bit-accurate LIF).
  loihi::ArithmeticMode arithmetic_mode = loihi::ArithmeticMode::kNengoLoihi;
  // Where negative weight exponents round. Only kPerSynapse (nengo-loihi,
  // loihi::SynapticInput) is implemented; kPerAccumulatedSum is accepted for
  // programs without negative exponents (where both agree) and Unimplemented
  // otherwise.
  loihi::WeightExpRounding weight_exp_rounding = loihi::WeightExpRounding::kPerSynapse;
  // Host spikes that may be queued for one step (all Send* calls between two
  // Step() calls). 0 picks max(64, total input axons of the program): every
  // axon once per step. The queue is allocated at Create, so Send* never
  // allocates; beyond the capacity it returns ResourceExhausted.
  std::uint32_t max_host_spikes_per_step = 0;
  SimdPath simd_path = SimdPath::kAuto;
  // Threads that step this process's cores (the caller's thread is one of
  // them; 1 starts none). The cores are shared out as partition.h says, each
  // step runs deliver / update / emit on every share in parallel and ends at
  // a barrier. Outputs, spikes and counters are identical for every value.
  std::uint32_t threads = 1;
  // The ranks the cores are distributed over (null: this process alone).
  // With a context of N > 1 ranks every rank creates an Engine from the same
  // program and options; rank 0 drives it (host input, Step, resets, outputs,
  // the counters of every core) and every other rank calls Serve(), which
  // follows rank 0 until rank 0's engine is destroyed or calls Finish().
  // Outputs and counters on rank 0 are identical to a single-process run.
  std::shared_ptr<DistributedContext> context;
};

// How this engine's work is distributed, for reports and benchmarks.
struct DistributionStats {
  std::string context = "local";  // DistributedContext::name()
  int rank = 0;
  int ranks = 1;
  std::uint32_t threads = 1;
  bool whole_chips_per_rank = false;
  std::uint32_t cores_on_this_rank = 0;
  std::uint32_t compartments_on_this_rank = 0;
  // Spike messages and bytes this rank sent to other ranks (the payload of
  // the per-step exchange, its per-destination headers included), and the
  // bytes of counters and spikes gathered to rank 0, since Create.
  std::uint64_t messages_sent = 0;
  std::uint64_t exchange_bytes_sent = 0;
  std::uint64_t gather_bytes_sent = 0;
  std::uint64_t steps = 0;
};

// Where a flattened (global) compartment index lives.
struct CompartmentAddress {
  std::uint32_t core_id = 0;      // Program Core.id
  std::uint32_t compartment = 0;  // local to that core
  friend bool operator==(const CompartmentAddress&, const CompartmentAddress&) = default;
};

class Engine {
 public:
  // Runs ir::ValidateProgram (its codes and messages), then prepares
  // the flat tables. The engine keeps no reference to `program`.
  static StatusOr<Engine> Create(const ir::Program& program, const EngineOptions& options = {});

  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;
  ~Engine();

  // ------------------------------------------------------------ host input
  // All three queue spikes "sent at the next step" (see the diagram above).
  // None allocates. Codes: InvalidArgument for an unknown input / core / chip
  // or an axon out of range (the message names it), ResourceExhausted when
  // the step's host queue is full (nothing is queued then).

  // Network input `input_index`: one spike to every InputPort of that input.
  Status SendInput(std::uint32_t input_index);
  // One spike to input axon `axon` of the core with logical id `core_id`.
  Status SendHostSpike(std::uint32_t core_id, std::uint32_t axon);
  // As SendHostSpike, for an (chip, core, axon) triple as BiasSpikeTrain and
  // InputPort hold it; `chip` must be the core's chip.
  Status SendToAxon(std::uint32_t chip, std::uint32_t core_id, std::uint32_t axon);

  // ----------------------------------------------------------------- steps
  // Runs one timestep (phases above). No allocation, no checks. With a
  // context of several ranks, only rank 0 calls Step (the others Serve).
  void Step();

  // -------------------------------------------------------- distribution
  // Ranks other than 0: follow rank 0's engine (its Step, ResetState and
  // ResetCounters calls) until rank 0 calls Finish (or its engine is
  // destroyed). InvalidArgument on rank 0 or without a multi-rank context.
  Status Serve();
  // Rank 0: tells the other ranks' Serve to return. Idempotent; the
  // destructor calls it. No-op for a single rank.
  void Finish();
  DistributionStats distribution() const;
  // The number of the last step run; 0 after Create / ResetState.
  std::uint32_t current_step() const;

  // --------------------------------------------------------------- outputs
  // Spikes per network output (indexed by OutputPort.output) since the last
  // ClearOutputCounts (or Create / ResetState).
  std::span<const std::uint64_t> output_spike_counts() const;
  // 1 for each output whose compartment spiked in the last step, else 0.
  std::span<const std::uint8_t> last_step_output_spikes() const;
  void ClearOutputCounts();

  // Spikes of the compartments of Neuron slices, per Program.layers index,
  // since the last ClearLayerCounts (relay and bias compartments excluded).
  std::span<const std::uint64_t> layer_spike_counts() const;
  void ClearLayerCounts();

  // Global indices (see Address) of the compartments that spiked in the last
  // step, in ascending order; for tracing and for a timing model.
  std::span<const std::uint32_t> last_step_spikes() const;
  CompartmentAddress Address(std::uint32_t global_compartment) const;

  // ----------------------------------------------------------------- state
  // Hard reset of compartments first..first+count-1 of a core, as the
  // embedded x86 does: u = v = 0, refractory cleared (messages in flight are
  // kept). Counts compartments_reset. InvalidArgument for an unknown core or
  // a range outside the core. With several ranks the reset reaches a core
  // of another rank before its next step's delivery (equivalent, since
  // delivery only adds to q); ResourceExhausted when more resets than
  // 4 per core plus 64 are queued between two steps.
  Status ResetCompartments(std::uint32_t core_id, std::uint32_t first, std::uint32_t count);
  // Everything back to the state after Create: compartments, messages in
  // flight, queued host spikes, the step counter, output and layer counts
  // and the counters.
  void ResetState();

  // State of one compartment (tests, tracing). InvalidArgument when it does
  // not exist or when another rank steps its core.
  StatusOr<loihi::CompartmentState> compartment_state(std::uint32_t core_id,
                                                      std::uint32_t compartment) const;

  // -------------------------------------------------------------- counters
  // One entry per core, in Program.cores order.
  std::span<const CoreCounters> counters() const;
  void ResetCounters();

  // ------------------------------------------------------------- geometry
  std::uint32_t num_cores() const;
  std::uint32_t num_compartments() const;  // over all cores
  std::uint32_t num_inputs() const;
  std::uint32_t num_outputs() const;
  std::uint32_t num_layers() const;
  // Tiles (over all chips) holding at least one core of the program: what
  // the end-of-step barrier spans.
  std::uint32_t tiles_in_use() const;
  // Bytes held by the engine's tables and state (capacity, not size).
  std::size_t memory_bytes() const;

 private:
  friend class BatchEngine;  // builds its lanes from the same prepared tables
  struct Impl;
  explicit Engine(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_ENGINE_H_
