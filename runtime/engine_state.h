// The engine's prepared state (internal to the runtime library): the flat
// structure-of-arrays tables the delivery planner (delivery_planner.cc)
// builds once in Engine::Create, and the state the step (engine_step.cc)
// advances. engine.cc holds the public API over it.
#ifndef SDDPG_RUNTIME_ENGINE_STATE_H_
#define SDDPG_RUNTIME_ENGINE_STATE_H_

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "huge_page_allocator.h"
#include "kernels/block_add.h"
#include "sddpg/base/status.h"
#include "sddpg/base/text_format.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/distributed_context.h"
#include "sddpg/runtime/engine.h"

namespace sddpg::runtime {
namespace engine_internal {

constexpr std::size_t Idx(Counter c) { return static_cast<std::size_t>(c); }

// Precomputed route of all output axons of one compartment (summed), so a
// spike adds four numbers instead of walking its targets' locations.
struct RouteTotals {
  std::uint32_t east_west = 0;
  std::uint32_t north_south = 0;
  std::uint32_t inter_chip = 0;
  std::uint32_t within_tile = 0;
};

// What phase (3) reads for a spiking compartment, in one 32-byte record.
struct alignas(32) EmitInfo {
  std::uint32_t out_begin = 0;   // its output axons: out_target[out_begin ..
  std::uint32_t out_count = 0;   //   .. out_begin + out_count)
  std::uint32_t layer_slot = 0;  // Program.layers index, num_layers if none
  std::uint32_t unused = 0;
  RouteTotals route;
};

struct CoreSlice {
  std::uint32_t id = 0;
  loihi::CoreLocation location;
  std::uint32_t comp_begin = 0;
  std::uint32_t comp_end = 0;
  std::uint32_t axon_begin = 0;
  std::uint32_t num_axons = 0;
  std::uint32_t run_begin = 0;  // this core's ProfileRuns
  std::uint32_t run_end = 0;
};

// Consecutive compartments of one core that share a profile.
struct ProfileRun {
  std::uint32_t begin = 0;  // global compartment
  std::uint32_t end = 0;
  std::uint32_t profile = 0;  // index into Impl::profiles
};

struct Profile {
  loihi::StepParams params;
  bool has_bias = false;
};

// Every SynapticInput is a multiple of 2^kWeightAlignShift, and divided by it
// fits int16 (|w * 2^7| <= 32768). So the weights are stored as int16 in
// units of 2^6 (half the bytes of the int32 inputs: delivery is bound by
// reading them), q accumulates in those units, and the update shifts q back
// before StepCompartment wraps it. Modulo 2^32 this is the exact sum x 2^6,
// and the 22-bit wrap only sees the low bits, so the result is identical.
// The planner checks the division is exact for every weight.
constexpr int kQUnitShift = loihi::kWeightAlignShift;

// Dense lists of the same target range and length form one delivery group:
// every message into a group is summed by one BlockAdd call. The compiled
// program gives each source an excitatory and an inhibitory list per target
// core, so a spike's messages alternate between groups and only a bucketing
// of the whole step's messages (addition modulo 2^32 commutes, so the order
// of delivery cannot change q) lets the block kernel see more than one row.
struct DeliveryGroup {
  static constexpr std::uint8_t kInt16Rows = 0xFF;
  std::uint32_t base = 0;  // first target compartment (global)
  std::uint32_t len = 0;   // padded row length, a multiple of kRowPad
  std::uint32_t core = 0;  // core index
  // kInt16Rows, or s: every row of the group is also in dense_weight8 as
  // int8 mantissas m with value m << s (Engine::Impl::PlanNarrowRows).
  std::uint8_t narrow_shift = kInt16Rows;
};

// Dense rows are zero-padded to whole vectors so the kernels never run their
// scalar tails; q has kRowPad slack entries past the last compartment, and
// adding the padding's zeros to a neighbour's q leaves it unchanged. Rows
// start at multiples of kRowPad entries of a 64-byte aligned table, so a
// 512-bit load of int16 weights (32) never splits a cache line.
constexpr std::uint32_t kRowPad = 32;
constexpr std::uint32_t kNoGroup = 0xFFFFFFFFu;
// An axon (and its messages) whose list has synaptic delays (lnet schema 4):
// delivered synapse by synapse like a sparse list, each entry with delay d
// into the core's delay ring slot of step s + d (Impl::delay_ring). Every
// group index is below it.
constexpr std::uint32_t kDelayedGroup = 0xFFFFFFFEu;
// A sparse list becomes a dense row when the row is at most this many
// targets per synapse of the list.
constexpr std::uint32_t kMaxRowWidthPerSynapse = 4;

// What a spike delivers into one group, or through one sparse axon. A
// compartment's output axons into the same group (its excitatory and
// inhibitory lists into one slice) always arrive together, so their rows are
// summed at Create into one row: half the messages and half the adds.
struct EmittedMessage {
  std::uint32_t group = kNoGroup;  // kNoGroup: the sparse axon `axon`
  std::uint32_t row = 0;           // in dense_weight
  std::uint32_t ops = 0;           // synaptic ops (sum of the lists' lengths)
  std::uint32_t messages = 0;      // output axons merged
  std::uint32_t axon = 0;          // the first merged axon (the only one if sparse)
  std::uint32_t core = 0;          // target core index
  std::uint32_t sparse_ops = 0;    // of `ops`, those read from sparse-encoded lists
};

// Counts of the messages filed into one delivery group for the next
// delivery (Impl::group_pending).
struct GroupCounts {
  std::uint64_t messages = 0;  // output axons
  std::uint64_t ops = 0;
  std::uint64_t sparse_ops = 0;
};

// Compartments [previous run's end, end) of one core: their layer slot and
// their messages' groups, run_groups[groups_begin .. + groups_count), or
// groups_count kPerMessage, or kSparseSingles: every compartment's only
// message is one sparse list, its spike record at sparse_spikes[groups_begin
// + (compartment - the run's first)]. same_counts: every compartment's j-th message
// has the counts of run_groups[groups_begin + j] (so a run's are a product).
// affine_rows: compartment c's j-th message has the row
// run_groups[groups_begin + j].row_base + c * row_stride (modulo 2^32: the
// planner appends a layer's rows in compartment order), so the emit phase
// files rows without reading the message records. uniform_emit: every
// compartment of the run has this out_count and these route counts, so the
// emit phase reads no EmitInfo.
struct EmitRun {
  static constexpr std::uint32_t kPerMessage = 0xFFFFFFFFu;
  static constexpr std::uint32_t kSparseSingles = 0xFFFFFFFEu;
  std::uint32_t end = 0;  // global compartment
  std::uint32_t layer_slot = 0;
  std::uint32_t groups_begin = 0;
  std::uint32_t groups_count = 0;
  bool same_counts = false;
  bool affine_rows = false;
  bool uniform_emit = false;
  // Otherwise (emit_fit32: every entry times the run's length < 2^32) the
  // spikes' out_count and route counts are summed over the run's spike
  // flags from run_emit[f][emit_at + c], f = out_count, east_west,
  // north_south, inter_chip, within_tile (zero-padded to kCountBlock).
  bool emit_fit32 = false;
  std::uint32_t emit_at = 0;
  bool has_output = false;  // holds a network output (EndStep reads its last_spike_step)
  std::uint32_t out_count = 0;
  RouteTotals route;
};

// The emit phase sums a run's counts over whole blocks of this many spike
// flags (engine_step.cc RunCounts): the count tables are zero-padded to it
// and the flags have this much slack, so the vector loop has no scalar tail.
constexpr std::uint32_t kCountBlock = 64;
constexpr std::size_t CountBlocks(std::size_t n) {  // n rounded up to whole blocks
  return (n + kCountBlock - 1) / kCountBlock * kCountBlock;
}

struct RunGroup {
  std::uint32_t group = 0;
  std::uint32_t messages = 0;  // the first compartment's message's counts
  std::uint32_t ops = 0;
  std::uint32_t sparse_ops = 0;
  std::uint32_t row_base = 0;  // affine_rows only
  std::uint32_t row_stride = 0;
  // Otherwise compartment c's row is run_rows[rows_at + c], and without
  // same_counts its counts are run_messages, run_ops and run_sparse_ops
  // [counts_at + c] (modulo 2^32: the tables hold a run's compartments
  // contiguously, so the emit phase sums them over the run's spike flags
  // as a vector dot product, or reads one entry a spike).
  std::uint32_t rows_at = 0;
  std::uint32_t counts_at = 0;
  bool counts_fit32 = false;  // every table entry times the run's length < 2^32
  // Which tables the emit phase sums: run_messages unless every message has
  // `messages` output axons; run_sparse_ops unless none (kNoneSparse) or all
  // (kAllSparse) of every message's ops are read from sparse-encoded lists.
  enum SparseForm : std::uint8_t { kSparseTable, kNoneSparse, kAllSparse };
  bool same_messages = false;
  SparseForm sparse_form = kSparseTable;
};

// Undelayed sparse lists (Engine only; the batched engine keeps them in
// weight / target) are in Impl::sparse_synapse, 16-bit words, in one of two
// forms chosen per list:
//  - narrow, one word per synapse: the weight (SynapticInput / 2^6) shifted
//    left by the core's target bits (Impl::sparse_target_bits: enough for
//    its last compartment, 10 for 1000) above the target's compartment
//    within its core, when every weight of the list fits the remaining bits
//    (a 32-synapse list of a 1000-compartment core with |w| <= 32: one
//    cache line);
//  - wide, two words per synapse: the compartment, then the weight (int16).
// The old per-synapse int16 weight + uint32 target took 6 bytes (a
// 32-synapse list: 3 lines). The lists are laid out by target core, then in
// the order the step emits them (ascending source compartment), so that a
// step's scattered lists are read at ascending addresses. A list's row (a
// sparse message's EmittedMessage.row, a sparse axon's dense_row) is its
// first word, kNarrowList set for the narrow form; its length is the
// message's ops (the axon's axon_ops): delivery needs no per-axon lookup.
constexpr std::uint32_t kNarrowList = 1u << 31;
constexpr std::uint32_t kWideTargetLimit = 0xFFFFu;  // a wide list's compartment word

// One sparse message of a step, as DeliverSparse reads it (no message
// record needed: its synaptic ops are len, its messages 1).
struct SparseJob {
  std::uint32_t row = 0;         // first word in sparse_synapse (| kNarrowList)
  std::uint32_t len = 0;         // entries
  std::uint32_t core = 0;        // target core index
  std::uint32_t sparse_ops = 0;  // len if Sparse-encoded, else 0
};

// Everything the emit phase reads for a spiking compartment of a
// kSparseSingles run (its one sparse message's job, its route counts; its
// message count is 1) in half a cache line, in compartment order: one
// record read a spike instead of the EmitInfo, its vm_offset and its
// EmittedMessage (three cache lines at the full chip's spike spacing).
struct alignas(32) SparseSpike {
  SparseJob job;
  RouteTotals route;
};

// One share of the cores (partition.h) that this process steps, by one
// thread. Its outboxes hold the messages its compartments emitted in a step,
// filed by the share that owns the target core, double-buffered by step
// parity: at step s a share reads the other shares' buffers (s - 1) & 1
// while they fill their buffers s & 1, so only the end-of-step barrier
// orders them.
struct WorkerState {
  std::uint32_t share = 0;                     // global share index (rank * threads + thread)
  std::uint32_t core_begin = 0, core_end = 0;  // core indices
  std::uint32_t comp_begin = 0, comp_end = 0;  // global compartments
  // out[b][dst_offset[d] .. + out_size[b][d]): messages (EmittedMessage
  // indices) for share d; dst_offset is the capacity layout (shares + 1).
  std::vector<std::uint32_t> out[2];
  std::vector<std::uint32_t> out_size[2];
  std::vector<std::uint32_t> dst_offset;
  std::vector<std::uint32_t> active;  // delivery scratch: groups with messages
  // One share only: the groups at active[0 .. n_filed) hold the messages the
  // last emit phase filed straight into their buckets (delivered next step).
  std::size_t n_filed = 0;
  std::vector<std::uint32_t> rows;  // delivery scratch: one group's rows
  // A step's sparse messages into this share's cores as jobs, in arrival
  // order and blocked by target core (sized to every sparse message into
  // them), and a count per own core + 1. One share only: the emit phase
  // files its sparse messages at sparse_jobs[0 .. n_sparse_filed), which the
  // next step delivers first.
  std::vector<SparseJob> sparse_jobs, sparse_blocked;
  std::vector<std::uint32_t> sparse_core_fill;
  std::size_t n_sparse_filed = 0;
  std::vector<std::uint64_t> layer_counts;  // this step's (num_layers + 1)
  std::size_t n_spikes = 0;                 // this step's, at spikes[comp_begin ..]
};

// Commands rank 0 broadcasts to the ranks in Engine::Serve.
enum class Command : std::uint32_t { kStep = 1, kResetState = 2, kResetCounters = 3, kFinish = 4 };

}  // namespace engine_internal

class ThreadTeam;

struct Engine::Impl {
  using CoreSlice = engine_internal::CoreSlice;
  using ProfileRun = engine_internal::ProfileRun;
  using EmitInfo = engine_internal::EmitInfo;
  using Profile = engine_internal::Profile;
  using DeliveryGroup = engine_internal::DeliveryGroup;
  using EmittedMessage = engine_internal::EmittedMessage;

  EngineOptions options;
  kernels::BlockAddFn block_add = nullptr;
  kernels::BlockAdd8Fn block_add8 = nullptr;  // nengo-loihi arithmetic only
  std::uint32_t num_inputs = 0;
  std::uint32_t num_outputs = 0;
  std::uint32_t num_layers = 0;
  std::uint32_t tiles_in_use = 0;

  std::vector<CoreSlice> cores;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> id_to_index;  // sorted by id

  // Compartments, global index.
  std::vector<std::int32_t> u;
  std::vector<std::int32_t> v;
  std::vector<std::uint8_t> refractory;
  std::vector<std::uint32_t> q;
  std::vector<std::uint8_t> spiked;  // scratch of the update phase
  // Per core: `quiet` when its last update found every compartment inactive
  // (so all its state is zero); `touched` when a message arrived this step.
  // A quiet core that nothing touched stays all-zero and cannot spike, so
  // the update phase only counts its compartments as inactive.
  std::vector<std::uint8_t> quiet;
  std::vector<std::uint8_t> touched;
  std::vector<ProfileRun> runs;
  std::vector<EmitInfo> emit;  // compartments emit_base.. (ranks > 1: this rank's)
  std::uint32_t emit_base = 0;
  // Ranks > 1, rank 0 only: every compartment's layer slot, which the
  // gather needs for the other ranks' spikes (emit holds its own only).
  std::vector<std::uint32_t> layer_slot;
  std::vector<std::uint32_t> last_spike_step;  // 0 = never; kept for outputs only
  std::vector<Profile> profiles;
  std::vector<std::uint32_t> out_target;  // global axon per output-axon entry

  // Input axons and synapses. The per-axon tables but axon_core start at
  // axon axon_base (ranks > 1: this rank's axons only; they are read only
  // when delivering into its own cores).
  std::uint32_t axon_base = 0;
  std::vector<std::uint32_t> syn_offset;  // +1
  std::vector<std::uint32_t> axon_group;  // kNoGroup for sparse lists
  // Offset into dense_weight; a sparse (kNoGroup) axon's first entry in
  // sparse_synapse instead, its length axon_ops.
  std::vector<std::uint32_t> dense_row;
  std::vector<std::uint32_t> axon_ops;         // list length per axon
  std::vector<std::uint32_t> axon_sparse_ops;  // list length per Sparse-encoded axon, else 0
  std::vector<std::uint32_t> axon_core;
  // Sparse lists synapse by synapse: every sparse list for the batched
  // engine; only the delayed ones (kDelayedGroup) for Engine, whose
  // undelayed sparse lists are in sparse_synapse (compact_sparse).
  std::vector<std::int16_t> weight;
  std::vector<std::uint32_t> target;
  bool compact_sparse = false;  // Engine::Create sets it; BatchEngine does not
  // Word sparse_align is at a 64-byte boundary: list offsets count from it.
  std::vector<std::uint16_t, engine_internal::HugePageAllocator<std::uint16_t>> sparse_synapse;
  std::vector<std::uint8_t> sparse_target_bits;  // per core (narrow lists)
  std::size_t sparse_align = 0;
  // Dense rows padded to kRowPad, from a cache-line aligned base.
  std::vector<std::int16_t, engine_internal::HugePageAllocator<std::int16_t>> dense_weight;
  // The rows of groups with a narrow_shift again, as int8 mantissas at the
  // same offsets (the other entries 0); empty if no group has one.
  std::vector<std::int8_t, engine_internal::HugePageAllocator<std::int8_t>> dense_weight8;
  std::vector<DeliveryGroup> groups;
  std::vector<std::uint32_t> group_count;
  // Synaptic delays (empty without them). syn_delay parallels weight/target.
  // A core with delays has ring_slots[k] = largest delay + 1 slots of its
  // compartments at delay_ring[ring_base[k] ..], slot s mod ring_slots[k]
  // holding what its update of step s adds to q; pending_until[k] is the
  // last step any slot is for, so the idle-core skip never drops it.
  bool has_delays = false;
  bool delays_supported = false;  // Engine::Create sets it; BatchEngine does not
  std::vector<std::uint8_t> syn_delay;
  std::vector<std::uint32_t> ring_slots;
  std::vector<std::uint32_t> ring_base;
  std::vector<std::uint32_t> pending_until;
  std::vector<std::uint32_t> delay_ring;
  std::vector<std::uint32_t> bucket_begin;
  std::vector<std::uint32_t> vm_offset;  // per compartment +1: its emitted messages
  std::vector<EmittedMessage> vms;
  std::vector<std::uint32_t> bucket;
  // The emit phase's runs (SummarizeEmitRuns): each core's compartments cut
  // into runs of consecutive compartments that share a layer slot and emit
  // into the same dense groups in the same order (EmitRun,
  // emit_runs[core_run_begin[k] .. core_run_begin[k + 1])). Compartments
  // whose only message is one sparse list form kSparseSingles runs (one
  // SparseSpike record a spike); other neighbours with a sparse or delayed
  // message form runs filed message by message (EmitRun::kPerMessage).
  //
  // One share (threads and ranks 1) files each emitted dense message's row
  // straight into its group's bucket at the emit phase, and its counts into
  // the group's group_pending, which the next step's delivery adds to the
  // target core's counters (so counters still change at delivery). A run's
  // spikes are filed group by group, the counts summed in registers.
  std::vector<engine_internal::EmitRun> emit_runs;
  std::vector<std::uint32_t> core_run_begin;                // per core + 1
  std::vector<engine_internal::RunGroup> run_groups;        // a run's, in message order
  std::vector<std::uint32_t> run_rows;                      // RunGroup::rows_at
  std::vector<std::uint32_t> run_messages;                  // RunGroup::counts_at
  std::vector<std::uint32_t> run_ops;                       // RunGroup::counts_at
  std::vector<std::uint32_t> run_sparse_ops;                // RunGroup::counts_at
  std::vector<std::uint32_t> run_emit[5];                   // EmitRun::emit_at
  std::vector<engine_internal::GroupCounts> group_pending;  // per group
  std::vector<engine_internal::SparseSpike> sparse_spikes;  // kSparseSingles runs

  // Ports.
  std::vector<std::uint32_t> input_offset;  // +1
  std::vector<std::uint32_t> input_axon;
  std::vector<std::uint32_t> output_compartment;

  // Queues, allocated to their maximum at Create; *_size is the used part.
  std::vector<std::uint32_t> host;  // host spikes sent at the next step
  std::size_t host_size = 0;
  std::vector<std::uint32_t> host_pending;  // host spikes delivered at the next step
  std::size_t host_pending_size = 0;
  std::vector<std::uint32_t> spikes;  // compartments that spiked last step (all ranks')
  std::size_t spikes_size = 0;

  // Distribution (partition.h): this process steps shares
  // [first_share, first_share + workers.size()).
  std::shared_ptr<DistributedContext> context;  // never null
  int rank = 0;
  int ranks = 1;
  bool whole_chips = false;
  std::uint32_t first_share = 0;
  std::uint32_t num_shares = 1;            // over all ranks
  std::vector<std::uint32_t> share_begin;  // per share + 1: first core index
  std::vector<std::uint32_t> core_share;   // per core: its share
  std::vector<std::uint32_t> vm_share;     // per EmittedMessage: target share (if > 1 share)
  std::vector<engine_internal::WorkerState> workers;
  std::unique_ptr<ThreadTeam> team;  // null for one thread
  std::uint32_t rank_core_begin = 0, rank_core_end = 0;

  // The per-step exchange between ranks (ranks > 1). Message blocks to rank
  // r: threads counts (one per share of r), then the messages share by share.
  std::vector<std::uint32_t> send_buf, recv_buf;
  std::vector<std::uint32_t> send_total, recv_total;  // per rank, this step
  std::vector<int> send_count, send_offset, recv_count, recv_offset;
  // inbox[t * ranks + r]: offset and count in recv_buf of rank r's messages
  // for local share t, delivered at the next step.
  std::vector<std::uint32_t> inbox_offset, inbox_count;
  // Gathers to rank 0: spikes and the counters of each rank's cores.
  std::vector<std::uint32_t> gather_spikes;
  std::vector<std::uint32_t> spike_counts;  // per rank, on rank 0
  std::vector<int> spike_gather_count, spike_gather_offset;
  std::vector<std::uint64_t> counter_send, counter_recv;
  std::vector<int> gather_count, gather_offset, counter_count, counter_offset;
  std::vector<std::uint32_t> command;  // header (3) + payload
  std::vector<std::uint32_t> resets;   // queued (core, first, count) for other ranks
  std::size_t resets_size = 0;
  bool finished = false;
  DistributionStats stats;

  std::uint32_t step = 0;
  std::vector<std::uint64_t> output_counts;
  std::vector<std::uint8_t> last_output;
  std::vector<std::uint64_t> layer_counts;  // num_layers + 1 (discard slot)
  std::vector<CoreCounters> counters;

  const CoreSlice* FindCore(std::uint32_t id) const {
    const auto it = std::lower_bound(id_to_index.begin(), id_to_index.end(), id,
                                     [](const std::pair<std::uint32_t, std::uint32_t>& e,
                                        std::uint32_t k) { return e.first < k; });
    if (it == id_to_index.end() || it->first != id) return nullptr;
    return &cores[it->second];
  }

  Status QueueHost(std::uint32_t core_id, std::uint32_t axon, const char* what) {
    const CoreSlice* core = FindCore(core_id);
    if (core == nullptr) {
      return InvalidArgumentError(Cat(what, ": core ", core_id, " does not exist"));
    }
    if (axon >= core->num_axons) {
      return InvalidArgumentError(Cat(what, ": axon ", axon, " >= core ", core_id,
                                      "'s num_input_axons (", core->num_axons, ")"));
    }
    if (host_size >= host.size()) return HostFull(1);
    host[host_size++] = core->axon_begin + axon;
    counters[static_cast<std::size_t>(core - cores.data())][Counter::kHostSpikesIn] += 1;
    return OkStatus();
  }

  Status HostFull(std::size_t wanted) const {
    return ResourceExhaustedError(Cat("host spikes for step ", step + 1, ": ", host_size, " + ",
                                      wanted, " exceeded max (", host.size(),
                                      ") per step. Raise EngineOptions.max_host_spikes_per_step."));
  }

  // The delivery planner (delivery_planner.cc): validates `program`, shares
  // the cores out over ranks and threads (PartitionShares), fills every
  // table above, then sizes the shares' queues (PlanShares). With several
  // ranks a rank holds the sparse synapse lists and dense rows of its own
  // cores only (DropRemoteRows), and the per-axon tables and emit records
  // of its own cores (TrimToOwnCores); the compartment state and the
  // message tables (vms, out_target) stay whole.
  Status Build(const ir::Program& program, const EngineOptions& options);
  Status PartitionShares(const ir::Program& program);
  void DropRemoteRows();
  void TrimToOwnCores();
  Status PlanShares();
  void SummarizeEmitRuns();
  void PlanNarrowRows();
  Status LayOutSparseLists(std::vector<std::uint32_t>& staged);  // compact_sparse only
  void PlanSparseInboxes();

  bool owns_core(std::uint32_t k) const { return k >= rank_core_begin && k < rank_core_end; }

  // A hard reset of compartments first..first+count-1 of core k also drops
  // their delayed input still in the ring: it belongs to the inference being
  // cleared (the float model drops what a delay pushes past step T).
  void ClearDelayRing(std::uint32_t k, std::uint32_t first, std::uint32_t count) {
    if (!has_delays || ring_slots[k] == 0) return;
    const std::size_t n_core = cores[k].comp_end - cores[k].comp_begin;
    for (std::uint32_t slot = 0; slot < ring_slots[k]; ++slot) {
      std::fill_n(delay_ring.begin() + ring_base[k] + slot * n_core + first, count, 0);
    }
  }

  // One timestep (engine_step.cc): on rank 0, broadcasts the step command
  // first; every rank then steps its shares, exchanges and gathers.
  void Step();
  void StepBody();                      // every rank: the step after the command
  void MergeShares();                   // this process's shares' spikes and layer counts
  void StepShare(std::uint32_t local);  // phases (1)-(3) of one share
  void Exchange();                      // spikes for other ranks' cores
  void GatherToLeader();                // spikes and counters to rank 0
  void EndStep();                       // merges shares, outputs, host queue
  void ApplyCommandPayload(std::size_t n_host, std::size_t n_resets);  // ranks > 0
  void ResetLocalState();
  void BroadcastCommand(engine_internal::Command op);
  ~Impl();
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_ENGINE_STATE_H_
