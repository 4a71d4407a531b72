// The engine's timestep (engine.h, phases (1)-(3)): delivery through the
// planner's tables, the compartment update and the emit phase. Nothing here
// allocates or checks: Create prepared and validated everything.
#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "engine_state.h"
#include "thread_team.h"

// The update phase is multi-versioned (as the portable delivery kernel is,
// kernels/block_add.h), with the vectoriser's cost model raised to "dynamic"
// (GCC's -O2 default, "very cheap", refuses any loop that needs an epilogue).
#if SDDPG_X86_DISPATCH
#define SDDPG_UPDATE_CLONES                                             \
  __attribute__((optimize("tree-vectorize", "vect-cost-model=dynamic"), \
                 target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define SDDPG_UPDATE_CLONES
#endif

namespace sddpg::runtime {
namespace {

using engine_internal::CoreSlice;
using engine_internal::DeliveryGroup;
using engine_internal::EmitInfo;
using engine_internal::EmitRun;
using engine_internal::EmittedMessage;
using engine_internal::GroupCounts;
using engine_internal::Idx;
using engine_internal::kDelayedGroup;
using engine_internal::kNoGroup;
using engine_internal::kQUnitShift;
using engine_internal::Profile;
using engine_internal::ProfileRun;
using engine_internal::RouteTotals;
using engine_internal::SparseJob;
using engine_internal::SparseSpike;

// An EmitInfo's four route counts as one 128-bit vector (GCC vector
// extension; one SSE2 add on every x86-64, one NEON add on arm64).
using RouteSums = std::uint32_t __attribute__((vector_size(sizeof(RouteTotals))));
static_assert(sizeof(RouteTotals) == 16 && offsetof(RouteTotals, east_west) == 0 &&
              offsetof(RouteTotals, north_south) == 4 && offsetof(RouteTotals, inter_chip) == 8 &&
              offsetof(RouteTotals, within_tile) == 12);

// The per-axon tables but axon_core start at axon axon_base (Impl).
struct DeliveryTables {
  std::uint32_t axon_base;
  const std::uint32_t* syn_offset;       // per axon, +1 (sparse lists)
  const std::uint32_t* axon_group;       // per axon: group, or kNoGroup if sparse
  const std::uint32_t* dense_row;        // per axon: its row in dense_weight
  const std::uint32_t* axon_core;        // per global axon: core index
  const std::uint32_t* axon_ops;         // per axon: its list's length
  const std::uint32_t* axon_sparse_ops;  // per axon: its length if Sparse-encoded, else 0
  const std::int16_t* weight;            // per synapse: SynapticInput / 2^6
  const std::uint32_t* target;           // per synapse: global compartment
  const std::int16_t* dense_weight;      // padded dense rows
  const std::int8_t* dense_weight8;      // the narrow groups' rows (DeliveryGroup)
  const DeliveryGroup* groups;
  std::uint32_t* group_count;         // per group, all zero between steps
  const EmittedMessage* vms;          // what pending[0, n_emitted) index
  const std::uint32_t* bucket_begin;  // per group: its slice of bucket
  std::uint32_t* bucket;              // messages filed by group
  std::uint8_t* touched;              // per core: set when a message arrives
  kernels::BlockAddFn block_add;
  kernels::BlockAdd8Fn block_add8;
  // Synaptic delays (Impl, engine_state.h); only read for kDelayedGroup axons.
  std::uint32_t step;               // the step delivering (its update follows)
  const std::uint8_t* syn_delay;    // per synapse, parallel to weight
  const std::uint32_t* ring_slots;  // per core
  const std::uint32_t* ring_base;   // per core
  std::uint32_t* pending_until;     // per core
  std::uint32_t* delay_ring;
  const CoreSlice* cores;
  const std::uint16_t* sparse_synapse;     // undelayed sparse lists (engine_state.h)
  const std::uint8_t* sparse_target_bits;  // per core: a narrow list's compartment bits
};

// A delayed list (kDelayedGroup): entry j with delay d adds to q now (d = 0)
// or to the core's ring slot of step `step` + d, which that step's update
// moves into q. A delayed op costs the counters what an undelayed one does.
void DeliverDelayed(std::uint32_t la, std::uint32_t core, const DeliveryTables& t,
                    std::uint32_t* __restrict q) {
  const std::uint32_t begin = t.syn_offset[la];
  const std::uint32_t len = t.syn_offset[la + 1] - begin;
  const std::uint32_t slots = t.ring_slots[core];
  const std::uint32_t comp_begin = t.cores[core].comp_begin;
  const std::uint32_t n_core = t.cores[core].comp_end - comp_begin;
  std::uint32_t* __restrict ring = t.delay_ring + t.ring_base[core];
  std::uint32_t last = t.pending_until[core];
  for (std::uint32_t i = 0; i < len; ++i) {
    const std::uint32_t d = t.syn_delay[begin + i];
    const std::uint32_t tg = t.target[begin + i];
    const auto w = static_cast<std::uint32_t>(t.weight[begin + i]);
    if (d == 0) {
      q[tg] += w;
      continue;
    }
    const std::uint32_t at = t.step + d;
    ring[(at % slots) * n_core + (tg - comp_begin)] += w;
    last = std::max(last, at);
  }
  t.pending_until[core] = last;
}

// Adds a sparse list (engine_state.h: row is its first word | kNarrowList
// for the narrow form) to the q of its core. The words are read four (a
// narrow list) or two (a wide one: one synapse) a load, which halves the
// instructions a synapse costs (the adds into q bound the loop); on a
// big-endian host the words come one by one.
inline void ScatterList(const DeliveryTables& t, std::uint32_t row, std::uint32_t len,
                        std::uint32_t core, std::uint32_t* __restrict q) {
  constexpr bool kLittleEndian = std::endian::native == std::endian::little;
  std::uint32_t* __restrict q_core = q + t.cores[core].comp_begin;
  std::uint32_t i = 0;
  if ((row & engine_internal::kNarrowList) != 0) {
    const std::uint16_t* __restrict list = t.sparse_synapse + (row & ~engine_internal::kNarrowList);
    const std::uint32_t bits = t.sparse_target_bits[core];
    const std::uint32_t mask = (1u << bits) - 1;
    // A word pair w0 | w1 << 16: w0's weight is the pair shifted up by 16
    // then arithmetically down by 16 + bits, w1's the pair shifted down.
    const auto add_pair = [&](std::uint32_t pair) {
      q_core[pair & mask] +=
          static_cast<std::uint32_t>(static_cast<std::int32_t>(pair << 16) >> (16 + bits));
      q_core[(pair >> 16) & mask] +=
          static_cast<std::uint32_t>(static_cast<std::int32_t>(pair) >> (16 + bits));
    };
    if constexpr (kLittleEndian) {
      for (; i + 4 <= len; i += 4) {
        std::uint64_t quad;
        std::memcpy(&quad, list + i, sizeof(quad));
        add_pair(static_cast<std::uint32_t>(quad));
        add_pair(static_cast<std::uint32_t>(quad >> 32));
      }
    }
    for (; i < len; ++i) {
      const std::uint32_t e = list[i];
      q_core[e & mask] += static_cast<std::uint32_t>(
          static_cast<std::int32_t>(static_cast<std::int16_t>(e)) >> bits);
    }
    return;
  }
  const std::uint16_t* __restrict list = t.sparse_synapse + row;
  if constexpr (kLittleEndian) {
    for (; i < len; ++i) {
      std::uint32_t pair;  // compartment | weight << 16 (4-byte aligned)
      std::memcpy(&pair, list + 2 * i, sizeof(pair));
      q_core[pair & 0xFFFFu] += static_cast<std::uint32_t>(static_cast<std::int32_t>(pair) >> 16);
    }
  }
  for (; i < len; ++i) {
    q_core[list[2 * i]] += static_cast<std::uint32_t>(
        static_cast<std::int32_t>(static_cast<std::int16_t>(list[2 * i + 1])));
  }
}

// Prefetches the cache lines of a sparse list (up to kPrefetchLinesPerList;
// longer lists stream).
constexpr std::uint32_t kPrefetchLinesPerList = 4;
inline void PrefetchList(const DeliveryTables& t, std::uint32_t row, std::uint32_t len) {
  const bool narrow = (row & engine_internal::kNarrowList) != 0;
  const char* line =
      reinterpret_cast<const char*>(t.sparse_synapse + (row & ~engine_internal::kNarrowList));
  const char* end = line + std::size_t{len} * (narrow ? 2 : 4);
  for (std::uint32_t l = 0; l < kPrefetchLinesPerList && line < end; ++l, line += 64) {
    __builtin_prefetch(line);
  }
}

// Adds rows[0, count) of group grp to its compartments' q, from the int8
// copy of its rows where it has one (kernels/block_add.h).
inline void AddBlock(const DeliveryTables& t, const DeliveryGroup& grp, const std::uint32_t* rows,
                     std::size_t count, std::uint32_t* __restrict q) {
  if (grp.narrow_shift != DeliveryGroup::kInt16Rows) {
    t.block_add8(t.dense_weight8, rows, count, grp.len, grp.narrow_shift, q + grp.base);
  } else {
    t.block_add(t.dense_weight, rows, count, grp.len, q + grp.base);
  }
}

// Adds one message's list to q (host spikes, and delayed lists).
inline void DeliverOne(std::uint32_t a, const DeliveryTables& t, std::uint32_t* __restrict q,
                       CoreCounters* __restrict counters) {
  const std::uint32_t core = t.axon_core[a];
  const std::uint32_t la = a - t.axon_base;
  t.touched[core] = 1;
  CoreCounters& cc = counters[core];
  cc.value[Idx(Counter::kSynapticOps)] += t.axon_ops[la];
  cc.value[Idx(Counter::kSynapticOpsSparse)] += t.axon_sparse_ops[la];
  cc.value[Idx(Counter::kMessagesIn)] += 1;
  const std::uint32_t g = t.axon_group[la];
  if (g < kDelayedGroup) {
    AddBlock(t, t.groups[g], t.dense_row + la, 1, q);
    return;
  }
  if (g == kDelayedGroup) {
    DeliverDelayed(la, core, t, q);
    return;
  }
  ScatterList(t, t.dense_row[la], t.axon_ops[la], core, q);
}

// Delivers a step's sparse messages w.sparse_jobs[0, n) (all into cores of
// share w; filed by FileMessages, or by the emit phase of one share, from
// the message record they read anyway). Such a list is a few cache lines
// anywhere in the program's lists (tens of MiB for the full chip), so
// delivering them one by one as they arrive waits for memory at every
// message. Instead: (1) one pass over the jobs counts their ops into their
// cores' counters; (2) unless they already came in target-core order (a
// layer feeding the next), a counting sort blocks them by target core,
// keeping their order, so a core's 4 KiB of q stays in L1 while its lists
// are added and the lists are read at ascending addresses
// (LayOutSparseLists); (3) the scatter prefetches the lists kListsAhead
// jobs ahead. Addition modulo 2^32 commutes, so neither order changes q;
// the counters are sums.
constexpr std::size_t kListsAhead = 12;
constexpr std::size_t kEmitAhead = 8;  // spikes: the emit phase's record prefetch

void DeliverSparse(const DeliveryTables& t, engine_internal::WorkerState& w, std::size_t n,
                   std::uint32_t* __restrict q, CoreCounters* __restrict counters) {
  if (n == 0) return;
  const SparseJob* __restrict jobs = w.sparse_jobs.data();
  std::uint32_t* __restrict fill = w.sparse_core_fill.data();
  const std::uint32_t core_first = w.core_begin;
  // Consecutive jobs into one core are summed in registers (a counter
  // updated in memory job by job would wait for its own last store).
  bool in_core_order = true;
  std::uint32_t run_core = jobs[0].core;
  std::uint64_t ops = 0, sparse_ops = 0, msgs = 0;
  const auto end_run = [&](std::uint32_t next_core) {
    t.touched[run_core] = 1;
    CoreCounters& cc = counters[run_core];
    cc.value[Idx(Counter::kSynapticOps)] += ops;
    cc.value[Idx(Counter::kSynapticOpsSparse)] += sparse_ops;
    cc.value[Idx(Counter::kMessagesIn)] += msgs;
    fill[run_core - core_first + 1] += static_cast<std::uint32_t>(msgs);
    in_core_order = in_core_order && next_core >= run_core;
    run_core = next_core;
    ops = sparse_ops = msgs = 0;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const SparseJob& job = jobs[i];
    if (job.core != run_core) end_run(job.core);
    ops += job.len;
    sparse_ops += job.sparse_ops;
    msgs += 1;
  }
  end_run(run_core);
  const std::size_t n_cores = w.core_end - core_first;
  if (!in_core_order) {
    for (std::size_t k = 0; k < n_cores; ++k) fill[k + 1] += fill[k];
    SparseJob* __restrict blocked = w.sparse_blocked.data();
    for (std::size_t i = 0; i < n; ++i) blocked[fill[jobs[i].core - core_first]++] = jobs[i];
    jobs = blocked;
  }
  std::fill_n(fill, n_cores + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (i + kListsAhead < n) PrefetchList(t, jobs[i + kListsAhead].row, jobs[i + kListsAhead].len);
    const SparseJob& job = jobs[i];
    ScatterList(t, job.row, job.len, job.core, q);
  }
}

// A sparse message's job (a sparse message is never merged: one axon).
inline SparseJob SparseJobOf(const EmittedMessage& vm) {
  return {vm.row, vm.ops, vm.core, vm.sparse_ops};
}

// Files messages[0, n) (emitted by compartments) into their groups'
// buckets, appending each group's first message to active; sparse lists
// are queued for DeliverSparse (sparse, n_sparse) and delayed lists
// delivered at once. Each compartment spikes at most once a step, so the
// emitted messages into group g are at most the output-axon entries that
// target it: that is the size of g's bucket, and one pass files every
// message without a count pass first.
inline void FileMessages(const std::uint32_t* __restrict messages, std::size_t n,
                         const DeliveryTables& t, std::uint32_t* __restrict q,
                         CoreCounters* __restrict counters, std::uint32_t* __restrict active,
                         std::size_t& n_active, SparseJob* __restrict sparse,
                         std::size_t& n_sparse) {
  std::uint32_t* __restrict count = t.group_count;
  std::uint32_t* __restrict bucket = t.bucket;
  const std::uint32_t* __restrict bucket_begin = t.bucket_begin;
  for (std::size_t m = 0; m < n; ++m) {
    const std::uint32_t v = messages[m];
    const std::uint32_t g = t.vms[v].group;
    if (g == kNoGroup) {
      sparse[n_sparse++] = SparseJobOf(t.vms[v]);
      continue;
    }
    if (g == kDelayedGroup) {
      DeliverOne(t.vms[v].axon, t, q, counters);
      continue;
    }
    const std::uint32_t c = count[g]++;
    if (c == 0) active[n_active++] = g;
    bucket[bucket_begin[g] + c] = v;
  }
}

// Sums every filed group's rows in one block per group (addition modulo
// 2^32 commutes, so the filing order cannot change q) and clears the counts.
void FlushGroups(const DeliveryTables& t, const std::uint32_t* __restrict active,
                 std::size_t n_active, std::uint32_t* __restrict rows, std::uint32_t* __restrict q,
                 CoreCounters* __restrict counters) {
  std::uint32_t* __restrict count = t.group_count;
  for (std::size_t i = 0; i < n_active; ++i) {
    const std::uint32_t g = active[i];
    const DeliveryGroup& grp = t.groups[g];
    const std::uint32_t c = count[g];
    count[g] = 0;
    const std::uint32_t* __restrict in = t.bucket + t.bucket_begin[g];
    std::uint64_t ops = 0;
    std::uint64_t sparse_ops = 0;
    std::uint64_t msgs = 0;
    for (std::uint32_t r = 0; r < c; ++r) {
      const EmittedMessage& vm = t.vms[in[r]];
      rows[r] = vm.row;
      ops += vm.ops;
      sparse_ops += vm.sparse_ops;
      msgs += vm.messages;
    }
    t.touched[grp.core] = 1;
    CoreCounters& cc = counters[grp.core];
    cc.value[Idx(Counter::kSynapticOps)] += ops;
    cc.value[Idx(Counter::kSynapticOpsSparse)] += sparse_ops;
    cc.value[Idx(Counter::kMessagesIn)] += msgs;
    AddBlock(t, grp, rows, c, q);
  }
}

// One share: sums the groups the last emit phase filed (their buckets hold
// dense rows, their counts wait in pending), and clears them.
void FlushFiled(const DeliveryTables& t, const std::uint32_t* __restrict filed, std::size_t n_filed,
                GroupCounts* __restrict pending, std::uint32_t* __restrict q,
                CoreCounters* __restrict counters) {
  std::uint32_t* __restrict count = t.group_count;
  for (std::size_t i = 0; i < n_filed; ++i) {
    const std::uint32_t g = filed[i];
    const DeliveryGroup& grp = t.groups[g];
    const std::uint32_t c = count[g];
    count[g] = 0;
    t.touched[grp.core] = 1;
    CoreCounters& cc = counters[grp.core];
    GroupCounts& pg = pending[g];
    cc.value[Idx(Counter::kSynapticOps)] += pg.ops;
    cc.value[Idx(Counter::kSynapticOpsSparse)] += pg.sparse_ops;
    cc.value[Idx(Counter::kMessagesIn)] += pg.messages;
    pg = GroupCounts{};
    AddBlock(t, grp, t.bucket + t.bucket_begin[g], c, q);
  }
}

// Phase (2) over a run of compartments sharing one profile, with the
// profile's parameters loop-invariant so the loop vectorises. Inactive
// compartments (see engine.h) go through StepCompartment too: it leaves their
// all-zero state unchanged, and computing it is cheaper than a branch.
// Writes 1 to spiked[i] for each compartment that spiked; returns the number
// of active updates.
//
// The step is taken in its 32-bit form (loihi_model/arithmetic.h, equal bit
// for bit to the int64 one), so a vector holds 16 compartments instead of 8,
// as the batched engine's update does. Without a refractory period
// (refract_hold 0, always so in Lava arithmetic) a compartment's counter is 0
// forever (it starts at 0, resets write 0, a spike sets refract_hold), so the
// loop neither loads nor stores it (kRefractory false). kInRange: the
// voltage sum cannot leave int32 (loihi::VoltageSumFitsInt32), so the step
// needs no saturation; v is always 0 or a step's result, within [vmin, vmax].
template <bool kRefractory, bool kInRange>
__attribute__((always_inline)) inline std::uint32_t UpdateRunBody(
    std::uint32_t n, const loihi::StepParams& params, bool has_bias, std::uint32_t* __restrict q,
    std::int32_t* __restrict u, std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
    std::uint8_t* __restrict spiked) {
  const loihi::StepParams p = params;
  std::uint32_t active = 0;
  if (p.mode == loihi::ArithmeticMode::kLava) {
    // Lava's int32 arithmetic: q modulo 2^32, as the uint32 sum already is.
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::int32_t qw = static_cast<std::int32_t>(q[i] << kQUnitShift);
      q[i] = 0;
      std::int32_t ui = u[i];
      std::int32_t vi = v[i];
      std::uint8_t ri = kRefractory ? refractory[i] : 0;
      active += ((qw | ui | vi | ri) != 0) | has_bias;
      spiked[i] = loihi::StepLava32(qw, p, ui, vi, ri).spiked ? 1 : 0;
      u[i] = ui;
      v[i] = vi;
      if (kRefractory) refractory[i] = ri;
    }
    return active;
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::int32_t qw = loihi::WrapSigned32(q[i] << kQUnitShift, loihi::kQMagnitudeBits);
    q[i] = 0;
    std::int32_t ui = u[i];
    std::int32_t vi = v[i];
    std::uint8_t ri = kRefractory ? refractory[i] : 0;
    active += ((qw | ui | vi | ri) != 0) | has_bias;
    spiked[i] = (kInRange ? loihi::StepNengoLoihi32InRange(qw, p, ui, vi, ri).spiked
                          : loihi::StepNengoLoihi32(qw, p, ui, vi, ri).spiked)
                    ? 1
                    : 0;
    u[i] = ui;
    v[i] = vi;
    if (kRefractory) refractory[i] = ri;
  }
  return active;
}

__attribute__((always_inline)) inline std::uint32_t UpdateRunVector(
    std::uint32_t n, const loihi::StepParams& params, bool has_bias, std::uint32_t* __restrict q,
    std::int32_t* __restrict u, std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
    std::uint8_t* __restrict spiked) {
  const bool in_range = loihi::VoltageSumFitsInt32(params);
  if (params.refract_hold == 0) {
    return in_range ? UpdateRunBody<false, true>(n, params, has_bias, q, u, v, refractory, spiked)
                    : UpdateRunBody<false, false>(n, params, has_bias, q, u, v, refractory, spiked);
  }
  return in_range ? UpdateRunBody<true, true>(n, params, has_bias, q, u, v, refractory, spiked)
                  : UpdateRunBody<true, false>(n, params, has_bias, q, u, v, refractory, spiked);
}

// The vectorised loop takes kUpdateBlock compartments an iteration (16
// int32 lanes, byte stores of 64 flags); GCC leaves the rest of a run to a
// scalar epilogue about 15 times slower per compartment, which for the
// short runs of relays and read-outs cost as much as the long runs. So a
// run's last n % kUpdateBlock compartments are stepped as one full block in
// zeroed scratch arrays and copied back: the padding compartments start at
// rest, so their only effect is has_bias on the active count, taken off
// again.
constexpr std::uint32_t kUpdateBlock = 64;

SDDPG_UPDATE_CLONES
std::uint32_t UpdateRun(std::uint32_t n, const loihi::StepParams& params, bool has_bias,
                        std::uint32_t* __restrict q, std::int32_t* __restrict u,
                        std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
                        std::uint8_t* __restrict spiked) {
  const std::uint32_t whole = n - n % kUpdateBlock;
  std::uint32_t active =
      whole == 0 ? 0 : UpdateRunVector(whole, params, has_bias, q, u, v, refractory, spiked);
  const std::uint32_t tail = n - whole;
  if (tail == 0) return active;
  alignas(64) std::uint32_t tq[kUpdateBlock] = {};
  alignas(64) std::int32_t tu[kUpdateBlock] = {};
  alignas(64) std::int32_t tv[kUpdateBlock] = {};
  alignas(64) std::uint8_t tr[kUpdateBlock] = {};
  alignas(64) std::uint8_t ts[kUpdateBlock];
  std::memcpy(tq, q + whole, tail * sizeof(std::uint32_t));
  std::memcpy(tu, u + whole, tail * sizeof(std::int32_t));
  std::memcpy(tv, v + whole, tail * sizeof(std::int32_t));
  if (params.refract_hold != 0) std::memcpy(tr, refractory + whole, tail);
  active += UpdateRunVector(kUpdateBlock, params, has_bias, tq, tu, tv, tr, ts) -
            (kUpdateBlock - tail) * (has_bias ? 1u : 0u);
  std::memset(q + whole, 0, tail * sizeof(std::uint32_t));
  std::memcpy(u + whole, tu, tail * sizeof(std::int32_t));
  std::memcpy(v + whole, tv, tail * sizeof(std::int32_t));
  if (params.refract_hold != 0) std::memcpy(refractory + whole, tr, tail);
  std::memcpy(spiked + whole, ts, tail);
  return active;
}

// kSetPositions[m]: the positions 0..7 of the set bits of m in ascending
// order (the rest 0) and how many there are (x86-64's baseline has no
// popcount instruction; GCC would call libgcc).
struct SetPositions {
  alignas(32) std::uint32_t at[8];
  std::uint32_t count;
};
constexpr std::array<SetPositions, 256> kSetPositions = [] {
  std::array<SetPositions, 256> table{};
  for (std::uint32_t m = 0; m < 256; ++m) {
    std::uint32_t n = 0;
    for (std::uint32_t i = 0; i < 8; ++i) {
      if ((m >> i & 1) != 0) table[m].at[n++] = i;
    }
    table[m].count = n;
  }
  return table;
}();

// Writes the indices c in [begin, end) with fired[c] != 0 (fired is 0 or 1)
// to out, in order; returns how many. Branch-free per 8 compartments
// (firing is too irregular for a branch to predict), skipping 8 silent ones
// at a time: their 8 flags become a bit mask (one multiply gathers bit 0 of
// each byte into the top byte), whose set positions plus c are stored as 8
// indices at once; only the first count count. The stores reach up to 7
// slots past the last spike, never past out + (end - begin): callers give
// out room for every compartment.
std::size_t CompactSpikes(const std::uint8_t* __restrict fired, std::uint32_t begin,
                          std::uint32_t end, std::uint32_t* __restrict out) {
  using Indices8 = std::uint32_t __attribute__((vector_size(32)));
  std::size_t n = 0;
  std::uint32_t c = begin;
  for (; c + 8 <= end; c += 8) {
    std::uint64_t word;
    std::memcpy(&word, fired + c, sizeof(word));
    if (word == 0) continue;
    const auto mask = static_cast<std::uint32_t>((word * 0x0102040810204080ull) >> 56);
    const SetPositions& set = kSetPositions[mask];
    Indices8 indices;
    std::memcpy(&indices, set.at, sizeof(indices));
    indices += c;
    std::memcpy(out + n, &indices, sizeof(indices));
    n += set.count;
  }
  for (; c < end; ++c) {
    out[n] = c;
    n += fired[c];
  }
  return n;
}

// The counts of a run's messages into one group when they differ by
// compartment (RunGroup::counts_at). Dense: the dot products of the run's
// spike flags (0 or 1) with the tables that differ, in 32-bit lanes, and
// multi-versioned like the update (counts_fit32: the planner found each
// table's largest entry times the run's length below 2^32, else only the
// spike list is used): about one vector operation per 16 compartments,
// where reading the tables a spike at a time cost three dependent loads per
// spike and group. Sparse spikes take the spike list.
struct RunCountTables {
  const std::uint32_t* messages;
  const std::uint32_t* ops;
  const std::uint32_t* sparse_ops;
};

// The dot product of a run's spike flags with one table.
SDDPG_UPDATE_CLONES
std::uint64_t FlaggedSum(const std::uint8_t* __restrict flags, std::uint32_t n,
                         const std::uint32_t* __restrict table) {
  std::uint32_t sum = 0;
  for (std::uint32_t i = 0; i < n; ++i) sum += table[i] & (0u - std::uint32_t{flags[i]});
  return sum;
}

// dst[x] = base + spikes[x] * stride (EmitRun::affine_rows), multi-versioned:
// the x86-64 baseline has no 32-bit vector multiply (SSE2 emulates it).
SDDPG_UPDATE_CLONES
void FileAffineRows(std::uint32_t* __restrict dst, const std::uint32_t* __restrict spikes,
                    std::uint32_t m, std::uint32_t base, std::uint32_t stride) {
  for (std::uint32_t x = 0; x < m; ++x) dst[x] = base + spikes[x] * stride;
}

// A run's five emit tables (EmitRun::emit_at) summed over its spike flags.
SDDPG_UPDATE_CLONES
void FlaggedEmitSums(const std::uint8_t* __restrict flags, std::uint32_t n,
                     const std::uint32_t* const tables[5], std::size_t first,
                     std::uint32_t sums[5]) {
  const std::uint32_t* __restrict out = tables[0] + first;
  const std::uint32_t* __restrict ew = tables[1] + first;
  const std::uint32_t* __restrict ns = tables[2] + first;
  const std::uint32_t* __restrict ic = tables[3] + first;
  const std::uint32_t* __restrict wt = tables[4] + first;
  std::uint32_t s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t keep = 0u - std::uint32_t{flags[i]};
    s0 += out[i] & keep;
    s1 += ew[i] & keep;
    s2 += ns[i] & keep;
    s3 += ic[i] & keep;
    s4 += wt[i] & keep;
  }
  sums[0] = s0;
  sums[1] = s1;
  sums[2] = s2;
  sums[3] = s3;
  sums[4] = s4;
}

// Dense enough for the flag sums: m spikes in a run of len compartments.
inline bool DenseFlags(std::uint32_t m, std::uint32_t len) { return std::size_t{m} * 8 >= len; }

inline void RunCounts(const RunCountTables& t, const engine_internal::RunGroup& group,
                      std::uint32_t run_begin, std::uint32_t run_end, const std::uint8_t* fired,
                      const std::uint32_t* spikes, std::uint32_t m, std::uint64_t& messages,
                      std::uint64_t& ops, std::uint64_t& sparse_ops) {
  const std::uint32_t at = group.counts_at;
  const std::uint32_t len = run_end - run_begin;
  const std::size_t first = static_cast<std::uint32_t>(at + run_begin);
  if (group.counts_fit32 && DenseFlags(m, len)) {
    // Whole blocks: the flags past the run meet the tables' zero padding.
    const auto blocks = static_cast<std::uint32_t>(engine_internal::CountBlocks(len));
    const std::uint8_t* const flags = fired + run_begin;
    messages = group.same_messages ? std::uint64_t{group.messages} * m
                                   : FlaggedSum(flags, blocks, t.messages + first);
    ops = FlaggedSum(flags, blocks, t.ops + first);
    sparse_ops = group.sparse_form == engine_internal::RunGroup::kNoneSparse ? 0
                 : group.sparse_form == engine_internal::RunGroup::kAllSparse
                     ? ops
                     : FlaggedSum(flags, blocks, t.sparse_ops + first);
    return;
  }
  messages = ops = sparse_ops = 0;
  for (std::uint32_t x = 0; x < m; ++x) {
    const std::size_t i = static_cast<std::uint32_t>(at + spikes[x]);
    messages += t.messages[i];
    ops += t.ops[i];
    sparse_ops += t.sparse_ops[i];
  }
}

}  // namespace

void Engine::Impl::Step() {
  if (ranks > 1) BroadcastCommand(engine_internal::Command::kStep);
  StepBody();
}

void Engine::Impl::StepBody() {
  ++step;
  if (team) {
    team->Run();
  } else {
    StepShare(0);
  }
  MergeShares();
  if (ranks > 1) {
    Exchange();
    GatherToLeader();
  }
  EndStep();
}

void Engine::Impl::StepShare(std::uint32_t local) {
  engine_internal::WorkerState& w = workers[local];
  const std::uint32_t s = step;
  const std::uint32_t prev = (s - 1) & 1;  // what every share emitted at step s - 1
  const std::uint32_t next = s & 1;        // what this share emits now
  const bool one_share = num_shares == 1;

  // (1) deliver the messages sent at step s-1 to this share's cores: from
  // every share of this process, from the other ranks (received at the end
  // of step s-1), and from the host.
  const DeliveryTables tables{axon_base,
                              syn_offset.data(),
                              axon_group.data(),
                              dense_row.data(),
                              axon_core.data(),
                              axon_ops.data(),
                              axon_sparse_ops.data(),
                              weight.data(),
                              target.data(),
                              dense_weight.data(),
                              dense_weight8.data(),
                              groups.data(),
                              group_count.data(),
                              vms.data(),
                              bucket_begin.data(),
                              bucket.data(),
                              touched.data(),
                              block_add,
                              block_add8,
                              s,
                              syn_delay.data(),
                              ring_slots.data(),
                              ring_base.data(),
                              pending_until.data(),
                              delay_ring.data(),
                              cores.data(),
                              sparse_synapse.data() + sparse_align,
                              sparse_target_bits.data()};
  std::uint32_t* const qq = q.data();
  CoreCounters* const cnt = counters.data();
  std::size_t n_active = 0;
  // One share: the last emit phase filed its sparse messages already.
  std::size_t n_sparse = one_share ? w.n_sparse_filed : 0;
  for (const engine_internal::WorkerState& src : workers) {
    FileMessages(src.out[prev].data() + src.dst_offset[w.share], src.out_size[prev][w.share],
                 tables, qq, cnt, w.active.data(), n_active, w.sparse_jobs.data(), n_sparse);
  }
  if (ranks > 1) {
    for (int r = 0; r < ranks; ++r) {
      const std::size_t i = std::size_t{local} * static_cast<std::size_t>(ranks) + r;
      FileMessages(recv_buf.data() + inbox_offset[i], inbox_count[i], tables, qq, cnt,
                   w.active.data(), n_active, w.sparse_jobs.data(), n_sparse);
    }
  }
  DeliverSparse(tables, w, n_sparse, qq, cnt);
  if (one_share) {
    // The last emit phase filed the dense messages already (the outbox
    // holds only sparse and delayed ones, which file nothing).
    FlushFiled(tables, w.active.data(), w.n_filed, group_pending.data(), qq, cnt);
  } else {
    FlushGroups(tables, w.active.data(), n_active, w.rows.data(), qq, cnt);
  }
  for (std::size_t m = 0; m < host_pending_size; ++m) {
    const std::uint32_t a = host_pending[m];
    if (one_share || core_share[axon_core[a]] == w.share) DeliverOne(a, tables, qq, cnt);
  }

  // (2) update and (3) emit, core by core. Sizes and counters live in locals
  // so that stores through the array pointers cannot force them to memory.
  std::int32_t* const uu = u.data();
  std::int32_t* const vv = v.data();
  std::uint8_t* const rr = refractory.data();
  std::uint8_t* const fired = spiked.data();
  std::uint32_t* const sp = spikes.data() + w.comp_begin;
  std::uint32_t* const out = w.out[next].data();
  std::uint32_t* const out_size = w.out_size[next].data();
  const std::uint32_t* const dst_offset = w.dst_offset.data();
  const std::uint32_t* const to_share = vm_share.data();
  const EmitInfo* const emits = emit.data();  // from compartment emit_first
  const SparseSpike* const sparse_spike_table = sparse_spikes.data();
  const std::uint32_t emit_first = emit_base;
  const std::uint32_t* const vm_first = vm_offset.data();
  const EmittedMessage* const vm_all = vms.data();
  std::uint32_t* const group_filled = group_count.data();
  std::uint32_t* const bucket_at = bucket.data();
  const std::uint32_t* const bucket_first = bucket_begin.data();
  std::uint32_t* const filed = w.active.data();
  const std::uint32_t* const rows_of_runs = run_rows.data();
  const std::uint32_t* const emit_tables[5] = {run_emit[0].data(), run_emit[1].data(),
                                               run_emit[2].data(), run_emit[3].data(),
                                               run_emit[4].data()};
  const RunCountTables count_tables{run_messages.data(), run_ops.data(), run_sparse_ops.data()};
  GroupCounts* const pending = group_pending.data();
  std::uint32_t* const last_spike = last_spike_step.data();
  std::uint64_t* const layer_count = w.layer_counts.data();
  std::fill(w.out_size[next].begin(), w.out_size[next].end(), 0);
  std::size_t n_spikes = 0;
  std::size_t n_out = 0;
  std::size_t n_filed = 0;
  SparseJob* const sparse_out = w.sparse_jobs.data();  // delivered (consumed) above
  std::size_t n_sparse_out = 0;
  for (std::uint32_t k = w.core_begin; k < w.core_end; ++k) {
    const CoreSlice core = cores[k];
    CoreCounters& cc = counters[k];
    if (quiet[k] && !touched[k]) {
      cc.value[Idx(Counter::kCompartmentUpdatesInactive)] += core.comp_end - core.comp_begin;
      cc.value[Idx(Counter::kBarrierSyncs)] += 1;
      continue;
    }
    touched[k] = 0;
    const bool ring_core = has_delays && ring_slots[k] != 0;
    if (ring_core) {
      // This step's slot of the delay ring joins q (and is free again).
      const std::uint32_t n = core.comp_end - core.comp_begin;
      std::uint32_t* __restrict slot = delay_ring.data() + ring_base[k] + (s % ring_slots[k]) * n;
      std::uint32_t* __restrict qc = qq + core.comp_begin;
      for (std::uint32_t i = 0; i < n; ++i) {
        qc[i] += slot[i];
        slot[i] = 0;
      }
    }
    std::uint64_t active = 0;
    for (std::uint32_t r = core.run_begin; r < core.run_end; ++r) {
      const ProfileRun& run = runs[r];
      const Profile& p = profiles[run.profile];
      const std::uint32_t b = run.begin;
      active +=
          UpdateRun(run.end - b, p.params, p.has_bias, qq + b, uu + b, vv + b, rr + b, fired + b);
    }
    // The spikes, run by run of the core's emit runs: per run, the layer
    // count, each spike's step, its message count and route counts (summed
    // as one vector in a register; a product where the run's are uniform),
    // and with one share the filing of their dense messages group by group
    // (spike x's j-th message into slot filled + x of group j's bucket, its
    // counts summed in registers). A kSparseSingles run's spikes read their
    // sparse jobs (and their route counts unless uniform) from their
    // SparseSpike records.
    const std::size_t first_spike = n_spikes;
    RouteSums route_sums{};
    std::uint64_t messages = 0;
    std::uint32_t run_from = core.comp_begin;
    for (std::uint32_t r = core_run_begin[k]; r < core_run_begin[k + 1]; ++r) {
      const EmitRun& run = emit_runs[r];
      std::uint32_t* const run_sp = sp + n_spikes;
      const auto m = static_cast<std::uint32_t>(CompactSpikes(fired, run_from, run.end, run_sp));
      const std::uint32_t run_begin = run_from;
      run_from = run.end;
      if (m == 0) continue;
      n_spikes += m;
      layer_count[run.layer_slot] += m;
      // Only EndStep reads a spike's step, for the network's outputs.
      if (run.has_output) {
        for (std::uint32_t x = 0; x < m; ++x) last_spike[run_sp[x]] = s;
      }
      const bool singles = run.groups_count == EmitRun::kSparseSingles;
      if (run.uniform_emit) {
        messages += std::uint64_t{run.out_count} * m;
        RouteSums rs;
        std::memcpy(&rs, &run.route, sizeof(rs));
        route_sums += rs * m;
      } else if (singles) {
        messages += m;  // out_count 1
      } else if (one_share && run.emit_fit32 && DenseFlags(m, run.end - run_begin)) {
        // Sums over the run's flags (one share only: the whole blocks read
        // flags past the run, which another share may write).
        const auto blocks =
            static_cast<std::uint32_t>(engine_internal::CountBlocks(run.end - run_begin));
        const std::size_t first = static_cast<std::uint32_t>(run.emit_at + run_begin);
        std::uint32_t sums[5];
        FlaggedEmitSums(fired + run_begin, blocks, emit_tables, first, sums);
        messages += sums[0];
        RouteSums rs;
        std::memcpy(&rs, sums + 1, sizeof(rs));
        route_sums += rs;
      } else {
        for (std::uint32_t x = 0; x < m; ++x) {
          // Spikes are scattered over the core's records: fetch ahead.
          if (x + kEmitAhead < m) __builtin_prefetch(&emits[run_sp[x + kEmitAhead] - emit_first]);
          const EmitInfo& info = emits[run_sp[x] - emit_first];
          messages += info.out_count;
          RouteSums rs;
          std::memcpy(&rs, &info.route, sizeof(rs));
          route_sums += rs;
        }
      }
      if (singles) {
        if (!one_share && run.uniform_emit) continue;
        const SparseSpike* const records = sparse_spike_table + run.groups_begin;
        for (std::uint32_t x = 0; x < m; ++x) {
          // Spikes are scattered over the run's records: fetch ahead.
          if (x + kEmitAhead < m) __builtin_prefetch(&records[run_sp[x + kEmitAhead] - run_begin]);
          const SparseSpike& rec = records[run_sp[x] - run_begin];
          if (one_share) sparse_out[n_sparse_out++] = rec.job;
          if (!run.uniform_emit) {
            RouteSums rs;
            std::memcpy(&rs, &rec.route, sizeof(rs));
            route_sums += rs;
          }
        }
        continue;
      }
      if (!one_share) continue;
      if (run.groups_count != EmitRun::kPerMessage) {
        const engine_internal::RunGroup* const run_g = run_groups.data() + run.groups_begin;
        for (std::uint32_t j = 0; j < run.groups_count; ++j) {
          const std::uint32_t g = run_g[j].group;
          std::uint32_t* __restrict dst = bucket_at + bucket_first[g] + group_filled[g];
          std::uint64_t msgs = std::uint64_t{run_g[j].messages} * m;
          std::uint64_t ops = std::uint64_t{run_g[j].ops} * m;
          std::uint64_t sparse_ops = std::uint64_t{run_g[j].sparse_ops} * m;
          if (run.affine_rows) {
            const std::uint32_t base = run_g[j].row_base;
            const std::uint32_t stride = run_g[j].row_stride;
            FileAffineRows(dst, run_sp, m, base, stride);
          } else {
            const std::uint32_t at = run_g[j].rows_at;
            for (std::uint32_t x = 0; x < m; ++x) dst[x] = rows_of_runs[at + run_sp[x]];
          }
          if (!run.same_counts) {
            RunCounts(count_tables, run_g[j], run_begin, run.end, fired, run_sp, m, msgs, ops,
                      sparse_ops);
          }
          if (group_filled[g] == 0) filed[n_filed++] = g;
          group_filled[g] += m;
          GroupCounts& pg = pending[g];
          pg.messages += msgs;
          pg.ops += ops;
          pg.sparse_ops += sparse_ops;
        }
        continue;
      }
      for (std::uint32_t x = 0; x < m; ++x) {
        const std::uint32_t c = run_sp[x];
        // Spikes are scattered over the core's records: fetch ahead.
        if (x + kEmitAhead < m) __builtin_prefetch(&vm_all[vm_first[run_sp[x + kEmitAhead]]]);
        for (std::uint32_t j = vm_first[c]; j < vm_first[c + 1]; ++j) {
          const EmittedMessage& vm = vm_all[j];
          const std::uint32_t g = vm.group;
          if (g == kNoGroup) {
            sparse_out[n_sparse_out++] = SparseJobOf(vm);
            continue;
          }
          if (g == kDelayedGroup) {
            out[n_out++] = j;
            continue;
          }
          const std::uint32_t f = group_filled[g]++;
          if (f == 0) filed[n_filed++] = g;
          bucket_at[bucket_first[g] + f] = vm.row;
          GroupCounts& pg = pending[g];
          pg.messages += vm.messages;
          pg.ops += vm.ops;
          pg.sparse_ops += vm.sparse_ops;
        }
      }
    }
    if (!one_share) {
      for (std::size_t i = first_spike; i < n_spikes; ++i) {
        const std::uint32_t c = sp[i];
        for (std::uint32_t j = vm_first[c]; j < vm_first[c + 1]; ++j) {
          const std::uint32_t d = to_share[j];
          out[dst_offset[d] + out_size[d]++] = j;
        }
      }
    }
    RouteTotals hops;
    hops.east_west = route_sums[0];
    hops.north_south = route_sums[1];
    hops.inter_chip = route_sums[2];
    hops.within_tile = route_sums[3];
    // A core with delayed input still in its ring is not idle.
    quiet[k] = active == 0 && !(ring_core && pending_until[k] > s) ? 1 : 0;
    cc.value[Idx(Counter::kSpikesOut)] += n_spikes - first_spike;
    cc.value[Idx(Counter::kMessagesOut)] += messages;
    cc.value[Idx(Counter::kHopsEastWest)] += hops.east_west;
    cc.value[Idx(Counter::kHopsNorthSouth)] += hops.north_south;
    cc.value[Idx(Counter::kHopsInterChip)] += hops.inter_chip;
    cc.value[Idx(Counter::kMessagesWithinTile)] += hops.within_tile;
    cc.value[Idx(Counter::kCompartmentUpdatesActive)] += active;
    cc.value[Idx(Counter::kCompartmentUpdatesInactive)] +=
        (core.comp_end - core.comp_begin) - active;
    cc.value[Idx(Counter::kBarrierSyncs)] += 1;
  }
  if (one_share) {
    out_size[0] = static_cast<std::uint32_t>(n_out);
    w.n_filed = n_filed;
    w.n_sparse_filed = n_sparse_out;
  }
  w.n_spikes = n_spikes;
}

void Engine::Impl::MergeShares() {
  // Shares own ascending compartment ranges, so their spikes concatenated in
  // share order are ascending.
  std::size_t n = 0;
  for (engine_internal::WorkerState& w : workers) {
    if (w.n_spikes != 0 && w.comp_begin != n) {
      std::memmove(spikes.data() + n, spikes.data() + w.comp_begin,
                   w.n_spikes * sizeof(std::uint32_t));
    }
    n += w.n_spikes;
    for (std::size_t l = 0; l < layer_counts.size(); ++l) {
      layer_counts[l] += w.layer_counts[l];
      w.layer_counts[l] = 0;
    }
  }
  spikes_size = n;
}

void Engine::Impl::EndStep() {
  const std::uint32_t s = step;
  const std::uint32_t* const last_spike = last_spike_step.data();
  for (std::size_t o = 0; o < output_compartment.size(); ++o) {
    const std::uint8_t hit = last_spike[output_compartment[o]] == s ? 1 : 0;
    last_output[o] = hit;
    output_counts[o] += hit;
  }
  // Host spikes sent at step s are delivered with the spikes emitted at s.
  std::memcpy(host_pending.data(), host.data(), host_size * sizeof(std::uint32_t));
  host_pending_size = host_size;
  host_size = 0;
  stats.steps += 1;
}

}  // namespace sddpg::runtime
