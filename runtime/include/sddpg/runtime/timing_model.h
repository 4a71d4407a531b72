// The cycle-level timing model (`loihi-emu --timing cycle`): WHEN the chip
// would have done the work that the functional Engine (engine.h) computes.
//
// gem5's split: the timing model is a separate object that observes a
// functional Engine after each Step() through its const interface
// (counters(), last_step_spikes(), tiles_in_use()). It never changes
// functional state, so the spikes, counts and counters are identical with
// and without it (`--timing functional` simply never creates one).
//
//   Engine engine = ...;  TimingModel timing = ...;   // same Program
//   for each step:  engine.Send*(...);  engine.Step();  timing.Observe(engine);
//
// All latencies come from a loihi::EnergyProfile (synaptic_op and
// synaptic_op_sparse, message_in, compartment_active / _inactive, spike_out,
// message_out, spike_within_tile, hop_east_west / hop_north_south,
// link_buffer_messages, BarrierTime) and a loihi::BoardProfile
// (inter_chip_hop) of loihi_model/energy_profile.h; none is re-typed here.
// Times are double nanoseconds (loihi::Nanoseconds) from the start of the
// step.
//
// ------------------------------------------------------------ the model
//
// Step s on every core k, three stages back to back from time 0 (the end of
// step s-1's barrier):
//
//  (A) input   = messages_in(k, s) x message_in + dense synaptic ops(k, s) x
//      synaptic_op + synaptic_ops_sparse(k, s) x synaptic_op_sparse (the
//      entries of sparse-encoded lists cost their own latency).
//      The messages are those the engine delivers at step s: sent by
//      compartments at step s-1 (they crossed the mesh during step s-1, before
//      its barrier, and wait in k's input buffer) or by the host while the
//      engine was at step s-1 (the x86-to-core path is the host model's
//      business, as in the engine's counters: they are simply in the buffer
//      when step s starts). The core works through its buffer in arrival
//      order; every message is already there at time 0, so the stage takes
//      the sum of the per-message costs whatever the order, and the model
//      takes it from the engine's counter deltas (O(cores), not O(synapses)).
//      This is the choice that matches "a spike emitted at step t reaches its
//      targets' q at step t+1" and the engine's phase order (deliver, update,
//      emit): the synaptic ops of step-t spikes are charged to step t+1.
//  (B) update  = active(k, s) x compartment_active + inactive(k, s) x
//      compartment_inactive, the engine's own active/inactive split
//      (engine.h "choices"), from the counter deltas.
//  (C) output: the core's spikes in ascending compartment order (the order of
//      last_step_spikes()); each costs spike_out, then message_out per entry
//      of its output-axon list, and each message enters the network when its
//      message_out ends: the i-th message of a core leaves at
//      A + B + (spikes so far) x spike_out + i x message_out + the core's
//      stall so far (back pressure, below): a core whose message finds its
//      first link's buffer full waits, and everything it sends afterwards
//      leaves that much later. output_ns includes the stall.
//
// Network (mesh and board), event driven over the messages of one step:
//  - a message to a core of its own tile (same chip and tile, including its
//    own core) arrives spike_within_tile after it leaves; no link is used, so
//    it never waits (the tile-local path is not modelled as contended);
//  - otherwise XY dimension-ordered routing over the source chip's mesh:
//    |dx| hops along x (the east-west links, hop_east_west each), then |dy|
//    hops along y (north-south, hop_north_south each); x grows eastwards, y
//    northwards. MeshRouteCost's convention: an inter-tile message pays hops
//    only, no extra within-tile delivery at either end;
//  - a message to another chip takes that XY route on the SOURCE chip to the
//    target tile's coordinates, then the directed chip-to-chip link (one per
//    ordered chip pair, board.inter_chip_hop each) straight into the target
//    tile. This mirrors the engine's hop counters (|dx| + |dy| + 1
//    inter-chip hop; the real path via the chip edge is not modelled) and is
//    an uncalibrated estimate because the board latency is an assumption;
//  - every directed link (tile to neighbouring tile in one direction, or
//    chip to chip) carries one message at a time and is occupied for its hop
//    latency; messages wanting a busy link wait in a FIFO buffer at its
//    router (in the order they entered it; simultaneous events in injection
//    order: core order of the Program, then spike order, then output-axon
//    order);
//  - back pressure: a link's buffer holds at most B =
//    profile.link_buffer_messages messages (16 in both profiles, SANA-FE's
//    Loihi figure; the message crossing the link is not in it; B = 0:
//    unbounded). A message reaching the router of a link whose buffer is
//    full waits where it is: at its core, which then stalls (sends nothing
//    more until the message is in), or at the end of the link it has just
//    crossed, which then carries nothing else until the message is in. When
//    the link starts its buffer's head, the freed slot goes to the first
//    message that found the buffer full (FIFO), which frees what it held.
//    XY routes (and inter-chip links only at the end of a route) make the
//    link dependencies acyclic, so this never deadlocks. The target core's
//    input buffer is unbounded (its messages are processed in stage A of the
//    next step);
//  - queueing delay = sum over messages of (link start - time it reached the
//    router), over all links of its route, blocked time included; the
//    backpressure stall is the part spent waiting for a full buffer, and
//    blocked_messages counts how often a message found one full. With
//    unbounded buffers the model is the earlier one, event for event.
//
// End of step: active = the time at which every core has finished (C) and
// every message has reached its target core (then every link is idle too);
// latency = active + BarrierTime(profile, engine.tiles_in_use()): a step
// table by tile count for sanafe (SANA-FE's loihi.yaml), a line for
// davies2018 (loihi_model/energy_profile.h).
// Link utilisation of a step = busy time of the link / latency (barrier
// included); the report keeps the busiest link's.
//
// Per-step counts reported: messages the cores sent (host spikes are not
// network messages), split into within-tile and routed, and the E-W, N-S and
// inter-chip hops they took; they equal the step's deltas of the engine's
// messages_out, messages_within_tile and hops_* counters.
//
// Cost: Observe() is O(cores + spikes + messages + routed hops x log h):
// routes are precomputed per output axon at Create (deduplicated by source
// and target tile, with per-compartment hop totals), synaptic work comes
// from counter deltas, and the event heap holds only each core's next
// routed message plus the messages inside the network (each core's messages
// leave in order), so h stays around the number of sending cores. All
// buffers (per link and per message of a step) are allocated at Create, so
// Observe() never allocates. Its inputs are per core (counter deltas, the
// engine's ascending spike list) and events are ordered totally by (time,
// injection index), so the result does not depend on how the engine was
// run (threads, ranks).
#ifndef SDDPG_RUNTIME_TIMING_MODEL_H_
#define SDDPG_RUNTIME_TIMING_MODEL_H_

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/engine.h"

namespace sddpg::runtime {

// TimingMode and ParseTimingMode (`--timing functional|cycle`) live in
// controller.h, which decides whether to create a TimingModel.

struct TimingOptions {
  loihi::EnergyProfile profile = loihi::kDavies2018Profile;
  // Used only for messages between chips.
  loihi::BoardProfile board = loihi::kKapohoBayBoard;
};

// One core's busy time in one step (or summed over steps), by stage.
struct CoreStageTime {
  std::uint32_t core_id = 0;     // Program Core.id
  loihi::Nanoseconds input_ns;   // (A) message-in + synaptic ops
  loihi::Nanoseconds update_ns;  // (B) compartment updates
  loihi::Nanoseconds output_ns;  // (C) spike-out + message-out
  constexpr loihi::Nanoseconds busy_ns() const { return input_ns + update_ns + output_ns; }
};

struct StepTiming {
  std::uint32_t step = 0;         // Engine::current_step() of the observed step
  loihi::Nanoseconds latency_ns;  // active_ns + barrier_ns
  loihi::Nanoseconds active_ns;   // until every core and link is idle
  loihi::Nanoseconds barrier_ns;  // BarrierTime(profile, tiles_in_use)
  std::uint64_t messages = 0;     // sent by cores (within_tile + routed)
  std::uint64_t messages_within_tile = 0;
  std::uint64_t hops_east_west = 0;
  std::uint64_t hops_north_south = 0;
  std::uint64_t hops_inter_chip = 0;
  loihi::Nanoseconds queueing_delay_ns;      // summed over all messages
  loihi::Nanoseconds max_queueing_delay_ns;  // of one message
  loihi::Nanoseconds backpressure_stall_ns;  // of queueing_delay: waiting for a full buffer
  std::uint64_t blocked_messages = 0;        // times a message found a buffer full
  double max_link_utilisation = 0.0;         // busiest link's busy / latency, 0..1
  std::int32_t busiest_link = -1;            // index into TimingModel::links(), -1: none busy
  std::vector<CoreStageTime> cores;          // Program.cores order
  constexpr std::uint64_t hops() const {
    return hops_east_west + hops_north_south + hops_inter_chip;
  }
};

// Sums over the observed steps (max_* and max_link_utilisation: the maximum).
struct TimingTotals {
  std::uint64_t steps = 0;
  loihi::Nanoseconds latency_ns;
  loihi::Nanoseconds active_ns;
  loihi::Nanoseconds barrier_ns;
  std::uint64_t messages = 0;
  std::uint64_t messages_within_tile = 0;
  std::uint64_t hops_east_west = 0;
  std::uint64_t hops_north_south = 0;
  std::uint64_t hops_inter_chip = 0;
  loihi::Nanoseconds queueing_delay_ns;
  loihi::Nanoseconds max_queueing_delay_ns;
  loihi::Nanoseconds backpressure_stall_ns;
  std::uint64_t blocked_messages = 0;
  double max_link_utilisation = 0.0;
  std::vector<CoreStageTime> cores;
};

// TimingTotals divided by a number of inferences (counts become means).
// The maxima are not divided.
struct TimingPerInference {
  double inferences = 0.0;
  double steps = 0.0;
  loihi::Nanoseconds latency_ns;
  loihi::Nanoseconds active_ns;
  loihi::Nanoseconds barrier_ns;
  double messages = 0.0;
  double messages_within_tile = 0.0;
  double hops_east_west = 0.0;
  double hops_north_south = 0.0;
  double hops_inter_chip = 0.0;
  loihi::Nanoseconds queueing_delay_ns;
  loihi::Nanoseconds max_queueing_delay_ns;
  loihi::Nanoseconds backpressure_stall_ns;
  double blocked_messages = 0.0;
  double max_link_utilisation = 0.0;
  std::vector<CoreStageTime> cores;
};
// InvalidArgument when inferences == 0.
StatusOr<TimingPerInference> PerInference(const TimingTotals& totals, std::uint64_t inferences);

enum class LinkKind : std::uint8_t { kEast, kWest, kNorth, kSouth, kInterChip };
std::string_view LinkKindName(LinkKind kind);

// A directed link that some route of the program uses. Mesh links go from
// tile (tile_x, tile_y) of `chip` to its neighbour in direction `kind`;
// an inter-chip link goes from `chip` to `to_chip` (tile fields 0).
struct LinkInfo {
  LinkKind kind = LinkKind::kEast;
  std::uint16_t chip = 0;
  std::uint16_t to_chip = 0;
  std::uint8_t tile_x = 0;
  std::uint8_t tile_y = 0;
  loihi::Nanoseconds occupancy_ns;  // per message: the hop latency
};

class TimingModel {
 public:
  // Runs ir::ValidateProgram, then precomputes per compartment its
  // output-axon routes (deduplicated by source and target tile) and the
  // links they cross. InvalidArgument when the program spans more chips
  // than options.board has.
  static StatusOr<TimingModel> Create(const ir::Program& program,
                                      const TimingOptions& options = {});

  TimingModel(TimingModel&&) noexcept;
  TimingModel& operator=(TimingModel&&) noexcept;
  ~TimingModel();

  // Times the step the engine has just run; call it after EVERY Step() of an
  // engine created from the same Program. The step's work is the difference
  // between the engine's counters now and at the previous Observe; a
  // ResetCounters() or ResetState() of the engine between two steps is
  // recognised (the counters then hold exactly one step). Never allocates.
  // InvalidArgument, with nothing recorded, when the engine's shape differs
  // from the program's, when a step was skipped (the engine is not at the
  // step after the last observed one, nor at step 1), or when the counters
  // do not hold exactly one step of updates. Call Rebase() to resynchronise.
  Status Observe(const Engine& engine);

  // Takes the engine's current step and counters as the baseline without
  // timing anything (after stepping without Observe, e.g. a warm-up).
  // InvalidArgument when the engine's shape differs from the program's.
  Status Rebase(const Engine& engine);

  // The last observed step (zeros, step 0, before the first).
  const StepTiming& last_step() const;
  // Over all observed steps since Create / ResetTotals.
  const TimingTotals& totals() const;
  void ResetTotals();

  std::span<const LinkInfo> links() const;
  const TimingOptions& options() const;
  std::size_t memory_bytes() const;

 private:
  struct Impl;
  explicit TimingModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// One line, "key=value" fields separated by spaces, doubles in shortest
// round-trip form (std::to_chars): byte-identical for identical timings.
//   step=2 latency_ns=... active_ns=... barrier_ns=... messages=1 within_tile=0
//   hops_ew=1 hops_ns=0 hops_ic=0 queueing_ns=0 max_queueing_ns=0
//   backpressure_ns=0 blocked=0 max_link_util=... busiest_link=0
//   core0=19.8/9.7/35.1 core1=0/6/0
// (coreN = input/update/output ns of the core with id N).
std::string FormatStepTiming(const StepTiming& step);
// The same fields for totals (steps=N first, busiest_link omitted).
std::string FormatTimingTotals(const TimingTotals& totals);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_TIMING_MODEL_H_
