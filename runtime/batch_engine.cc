// The batched engine (batch_engine.h): the single-stream engine's prepared
// tables (delivery_planner.cc builds them, unchanged), with lane-minor state
// and a step that does each phase for all lanes at once. Phase order and
// arithmetic are the single-stream step's (engine_step.cc); only the loops
// run over lanes as well.
#include "sddpg/runtime/batch_engine.h"

#include <algorithm>
#include <cassert>
#include <cstdint>
#include <cstring>
#include <memory>
#include <utility>
#include <vector>

#include "engine_state.h"
#include "kernels/batch_add.h"
#include "thread_team.h"

// The vector helpers return vector types (ABI note under other -m flags);
// they are internal and inlined.
#pragma GCC diagnostic ignored "-Wpsabi"

#if SDDPG_X86_DISPATCH
#define SDDPG_BATCH_UPDATE_CLONES                                       \
  __attribute__((optimize("tree-vectorize", "vect-cost-model=dynamic"), \
                 target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define SDDPG_BATCH_UPDATE_CLONES
#endif

namespace sddpg::runtime {

using engine_internal::CoreSlice;
using engine_internal::EmitInfo;
using engine_internal::EmittedMessage;
using engine_internal::Idx;
using engine_internal::kNoGroup;
using engine_internal::kQUnitShift;
using engine_internal::kRowPad;

namespace {

// What the update of one run of compartments reports to the emit phase
// (the scan of the spikes, fused into the update so that it reads the
// spike bytes just written, still in L1).
struct RunScan {
  std::uint32_t first = 0;                     // global index of the run's first compartment
  const std::uint32_t* emit_class = nullptr;   // per compartment of the run: its class
  const std::uint8_t* has_messages = nullptr;  // per compartment of the run
  std::uint32_t* class_count = nullptr;        // class x P: spikes per class and lane
  std::uint32_t* active = nullptr;             // P: active updates per lane
  std::uint32_t* emitters = nullptr;           // compartments that spiked in some lane
};

// Phase (2) over the n compartments x P lanes (lane-minor) of a run sharing
// one profile: StepCompartment per element as UpdateRun in engine_step.cc
// does, in the step's 32-bit form (arithmetic.h: equal bit for bit, and 16
// elements to a 512-bit vector instead of 8), the lane loop vectorised (P
// a compile-time constant kLanes for the common lane counts). Writes each
// element's spike byte (0xFF spiked, else 0: the delivery kernels' lane
// masks as they are), adds each lane's active updates to scan.active, and
// for each compartment that spiked in some lane adds its spikes to its
// class's counts and lists it among the emitters when it has messages.
// Returns the new number of emitters. Q is the accumulator type: uint32
// (the sum modulo 2^32, as the single-stream engine keeps it) or, for
// nengo-loihi arithmetic only, uint16 (the sum modulo 2^16: the q wrap of
// q << 6 keeps 22 bits, so it depends on q modulo 2^16 alone and the result
// is identical).
//
// Without a refractory period (R = 1, refract_hold 0, and always in Lava
// arithmetic) the refractory counter of a compartment is 0 forever: it
// starts at 0, resets write 0, a spike sets it to refract_hold = 0 and
// otherwise it only counts down from a non-zero value. That loop then neither
// loads nor stores it (kRefractory false), which keeps it to 32-bit elements.
// kInRange: nengo-loihi arithmetic whose voltage sum cannot leave int32
// (loihi::VoltageSumFitsInt32: every voltage floor but 2^31), so the step
// needs no saturation; the engine keeps every v within [vmin, vmax].
template <typename Q, bool kLava, bool kRefractory, bool kInRange, std::uint32_t kLanes>
__attribute__((always_inline)) inline std::size_t UpdateRunBody(
    std::uint32_t n, std::uint32_t P, const loihi::StepParams& params, bool has_bias,
    Q* __restrict q, std::int32_t* __restrict u, std::int32_t* __restrict v,
    std::uint8_t* __restrict refractory, std::uint8_t* __restrict spikes, const RunScan& scan,
    std::size_t n_emitters) {
  if constexpr (kLanes != 0) P = kLanes;
  const loihi::StepParams p = params;
  const std::uint32_t bias_active = has_bias ? 1 : 0;
  std::uint32_t* __restrict active = scan.active;
  for (std::uint32_t c = 0; c < n; ++c) {
    const std::size_t o = std::size_t{c} * P;
    std::uint32_t any = 0;
    for (std::uint32_t b = 0; b < P; ++b) {
      const std::size_t i = o + b;
      std::int32_t qw;
      if constexpr (kLava) {
        qw = static_cast<std::int32_t>(static_cast<std::uint32_t>(q[i]) << kQUnitShift);
      } else {
        qw = loihi::WrapSigned32(static_cast<std::uint32_t>(q[i]) << kQUnitShift,
                                 loihi::kQMagnitudeBits);
      }
      q[i] = 0;
      std::int32_t ui = u[i];
      std::int32_t vi = v[i];
      std::uint8_t ri = kRefractory ? refractory[i] : 0;
      const std::uint32_t act = ((qw | ui | vi | ri) != 0 ? 1u : 0u) | bias_active;
      bool spiked;
      if constexpr (kLava) {
        spiked = loihi::StepLava32(qw, p, ui, vi, ri).spiked;
      } else if constexpr (kInRange) {
        spiked = loihi::StepNengoLoihi32InRange(qw, p, ui, vi, ri).spiked;
      } else {
        spiked = loihi::StepNengoLoihi32(qw, p, ui, vi, ri).spiked;
      }
      spikes[i] = spiked ? 0xFF : 0;
      any |= spiked ? 1u : 0u;
      active[b] += act;
      u[i] = ui;
      v[i] = vi;
      if (kRefractory) refractory[i] = ri;
    }
    if (any == 0) continue;
    std::uint32_t* __restrict cc = scan.class_count + std::size_t{scan.emit_class[c]} * P;
    for (std::uint32_t b = 0; b < P; ++b) cc[b] += spikes[o + b] & 1u;
    if (scan.has_messages[c]) scan.emitters[n_emitters++] = scan.first + c;
  }
  return n_emitters;
}

#define SDDPG_UPDATE_RUN_ARGS n, P, params, has_bias, q, u, v, refractory, spikes, scan, n_emitters

template <typename Q, bool kLava, bool kRefractory, bool kInRange>
__attribute__((always_inline)) inline std::size_t UpdateRunLanes(
    std::uint32_t n, std::uint32_t P, const loihi::StepParams& params, bool has_bias, Q* q,
    std::int32_t* u, std::int32_t* v, std::uint8_t* refractory, std::uint8_t* spikes,
    const RunScan& scan, std::size_t n_emitters) {
  switch (P) {
    case 32:
      return UpdateRunBody<Q, kLava, kRefractory, kInRange, 32>(SDDPG_UPDATE_RUN_ARGS);
    case 64:
      return UpdateRunBody<Q, kLava, kRefractory, kInRange, 64>(SDDPG_UPDATE_RUN_ARGS);
    case 128:
      return UpdateRunBody<Q, kLava, kRefractory, kInRange, 128>(SDDPG_UPDATE_RUN_ARGS);
    default:
      return UpdateRunBody<Q, kLava, kRefractory, kInRange, 0>(SDDPG_UPDATE_RUN_ARGS);
  }
}

template <typename Q>
__attribute__((always_inline)) inline std::size_t UpdateRunDispatch(
    std::uint32_t n, std::uint32_t P, const loihi::StepParams& params, bool has_bias, Q* q,
    std::int32_t* u, std::int32_t* v, std::uint8_t* refractory, std::uint8_t* spikes,
    const RunScan& scan, std::size_t n_emitters) {
  const bool hold = params.refract_hold != 0;
  if (params.mode == loihi::ArithmeticMode::kLava) {
    return hold ? UpdateRunLanes<Q, true, true, false>(SDDPG_UPDATE_RUN_ARGS)
                : UpdateRunLanes<Q, true, false, false>(SDDPG_UPDATE_RUN_ARGS);
  }
  if (loihi::VoltageSumFitsInt32(params)) {
    return hold ? UpdateRunLanes<Q, false, true, true>(SDDPG_UPDATE_RUN_ARGS)
                : UpdateRunLanes<Q, false, false, true>(SDDPG_UPDATE_RUN_ARGS);
  }
  return hold ? UpdateRunLanes<Q, false, true, false>(SDDPG_UPDATE_RUN_ARGS)
              : UpdateRunLanes<Q, false, false, false>(SDDPG_UPDATE_RUN_ARGS);
}

SDDPG_BATCH_UPDATE_CLONES
std::size_t UpdateRun(std::uint32_t n, std::uint32_t P, const loihi::StepParams& params,
                      bool has_bias, std::uint32_t* q, std::int32_t* u, std::int32_t* v,
                      std::uint8_t* refractory, std::uint8_t* spikes, const RunScan& scan,
                      std::size_t n_emitters) {
  return UpdateRunDispatch(SDDPG_UPDATE_RUN_ARGS);
}

SDDPG_BATCH_UPDATE_CLONES
std::size_t UpdateRun(std::uint32_t n, std::uint32_t P, const loihi::StepParams& params,
                      bool has_bias, std::uint16_t* q, std::int32_t* u, std::int32_t* v,
                      std::uint8_t* refractory, std::uint8_t* spikes, const RunScan& scan,
                      std::size_t n_emitters) {
  return UpdateRunDispatch(SDDPG_UPDATE_RUN_ARGS);
}
#undef SDDPG_UPDATE_RUN_ARGS

// counter[b] += value * n[b] for every lane.
inline void AddScaled(std::uint64_t* __restrict counter, std::uint32_t value,
                      const std::uint32_t* __restrict n, std::uint32_t lanes) {
  for (std::uint32_t b = 0; b < lanes; ++b) counter[b] += std::uint64_t{value} * n[b];
}

// q[b] += w where spike[b] is set (one sparse synapse, every lane; the
// spike bytes are 0 or 0xFF, whose int8 sign extension is 0 or ~0).
template <typename Q>
inline void AddWeightMasked(Q* __restrict q, std::int16_t w, const std::uint8_t* __restrict spike,
                            std::uint32_t lanes) {
  const auto x = static_cast<std::uint32_t>(std::int32_t{w});
  for (std::uint32_t b = 0; b < lanes; ++b) {
    const auto mask = static_cast<std::uint32_t>(std::int32_t{static_cast<std::int8_t>(spike[b])});
    q[b] = static_cast<Q>(q[b] + (x & mask));
  }
}

// q[b] += w * n[b]: n host spikes of lane b to one synapse (modulo 2^32, the
// same as adding w n times).
template <typename Q>
inline void AddWeightScaled(Q* __restrict q, std::int16_t w, const std::uint32_t* __restrict n,
                            std::uint32_t lanes) {
  const auto x = static_cast<std::uint32_t>(std::int32_t{w});
  for (std::uint32_t b = 0; b < lanes; ++b) q[b] = static_cast<Q>(q[b] + x * n[b]);
}

// The emit phase's per-lane statistics of a compartment (spikes, messages,
// hops, layer, and the synaptic ops, sparse ops and messages its spike
// delivers into each target core at the next step) are its spike indicator
// times constants of the compartment; compartments of a core with the same
// constants form one emit class, so a step counts spikes per class and lane
// and multiplies once per core.
struct ClassMessage {  // what one emitted message adds to its target core
  std::uint32_t core = 0;
  std::uint32_t ops = 0;
  std::uint32_t sparse_ops = 0;
  std::uint32_t messages = 0;
  friend bool operator==(const ClassMessage&, const ClassMessage&) = default;
};
struct EmitClass {
  std::uint32_t out_count = 0;
  engine_internal::RouteTotals route;
  std::uint32_t layer_slot = 0;
  std::uint32_t msg_begin = 0, msg_end = 0;  // its messages in State::class_msgs
  bool SameStatsAs(const EmitClass& o) const {
    return out_count == o.out_count && route.east_west == o.route.east_west &&
           route.north_south == o.route.north_south && route.inter_chip == o.route.inter_chip &&
           route.within_tile == o.route.within_tile && layer_slot == o.layer_slot &&
           msg_end - msg_begin == o.msg_end - o.msg_begin;
  }
};

// out[b] += coefficient * count[b].
inline void AddCounts(std::uint64_t* __restrict out, const std::uint32_t* __restrict count,
                      std::uint32_t coefficient, std::uint32_t P) {
  if (coefficient == 0) return;
  for (std::uint32_t b = 0; b < P; ++b) out[b] += std::uint64_t{coefficient} * count[b];
}

// sum[b] += coefficient * count[b] (one step's delivered ops, 32 bits as
// the single-stream engine's per-step sums).
inline void AddCounts32(std::uint32_t* __restrict sum, const std::uint32_t* __restrict count,
                        std::uint32_t coefficient, std::uint32_t P) {
  if (coefficient == 0) return;
  for (std::uint32_t b = 0; b < P; ++b) sum[b] += coefficient * count[b];
}

// Where one core's per-class spike counts go: per lane, the core's
// counters (each counters(Counter) a row of P), the layer counts and the
// target cores' delivered sums (ops, sparse ops, messages: 3 rows of P per
// core).
struct ClassSinks {
  std::uint64_t* counters = nullptr;  // the core's kNumCounters x P
  std::uint64_t* layer_counts = nullptr;
  std::uint32_t* delivered = nullptr;
  std::uint64_t* row(Counter c) const { return counters + std::size_t{Idx(c)} * P; }
  std::uint32_t P = 0;
};

// The emit phase's per-lane statistics of one core's step from its spikes
// per class (class_count, n_class x P): every counter that is the spike
// indicator times a constant of the compartment. Classes without a spike
// in any lane are skipped; multi-versioned like the update, since programs
// whose compartments differ in their message constants have about as many
// classes as compartments.
SDDPG_BATCH_UPDATE_CLONES
void AccountClasses(const EmitClass* classes, std::uint32_t n_class,
                    const std::uint32_t* class_count, const ClassMessage* class_msgs,
                    const ClassSinks& sinks) {
  const std::uint32_t P = sinks.P;
  for (std::uint32_t i = 0; i < n_class; ++i) {
    const EmitClass& ec = classes[i];
    const std::uint32_t* cnt = class_count + std::size_t{i} * P;
    std::uint32_t any = 0;
    for (std::uint32_t b = 0; b < P; ++b) any |= cnt[b];
    if (any == 0) continue;
    AddCounts(sinks.row(Counter::kSpikesOut), cnt, 1, P);
    AddCounts(sinks.row(Counter::kMessagesOut), cnt, ec.out_count, P);
    AddCounts(sinks.row(Counter::kHopsEastWest), cnt, ec.route.east_west, P);
    AddCounts(sinks.row(Counter::kHopsNorthSouth), cnt, ec.route.north_south, P);
    AddCounts(sinks.row(Counter::kHopsInterChip), cnt, ec.route.inter_chip, P);
    AddCounts(sinks.row(Counter::kMessagesWithinTile), cnt, ec.route.within_tile, P);
    AddCounts(sinks.layer_counts + std::size_t{ec.layer_slot} * P, cnt, 1, P);
    for (std::uint32_t j = ec.msg_begin; j < ec.msg_end; ++j) {
      const ClassMessage& msg = class_msgs[j];
      std::uint32_t* in = sinks.delivered + std::size_t{msg.core} * 3 * P;
      AddCounts32(in, cnt, msg.ops, P);
      AddCounts32(in + P, cnt, msg.sparse_ops, P);
      AddCounts32(in + 2 * P, cnt, msg.messages, P);
    }
  }
}

}  // namespace

struct BatchEngine::State {
  std::unique_ptr<Engine::Impl> plan;  // the prepared tables; its own state is unused
  kernels::BatchAddFn batch_add = nullptr;
  std::vector<std::int32_t> dense_weight32;  // the plan's dense rows, widened
  std::uint32_t lanes = 0;
  std::uint32_t P = 0;  // padded lanes
  std::uint32_t total_comp = 0;
  std::uint32_t total_axons = 0;
  std::uint32_t step = 0;

  // Lane-minor compartment state: index c * P + b.
  // Accumulators, (total_comp + kRowPad) * P: 16-bit (q16) with nengo-loihi
  // arithmetic (narrow), else 32-bit (q); the other stays empty.
  bool narrow = false;
  std::vector<std::uint32_t> q;
  std::vector<std::uint16_t> q16;
  kernels::BatchAdd16Fn batch_add16 = nullptr;
  std::vector<std::int32_t> u, v;
  std::vector<std::uint8_t> refractory;
  // Per element: 0xFF if it spiked at its last update, else 0. The
  // emitters' rows are the delivery kernels' lane masks as they are.
  std::vector<std::uint8_t> spikes;
  std::vector<std::uint8_t> quiet, touched;  // per core, over all lanes
  std::vector<std::uint32_t> active;         // P: one core's active updates per lane

  // The compartments (with emitted messages) that spiked in the last step
  // in at least one lane (their lane masks are their rows of spikes).
  std::vector<std::uint32_t> emitters;
  std::vector<std::uint32_t> mask_scratch;  // the kernels': widest bucket x P words
  // Emit classes: per core [class_begin[k], class_begin[k + 1]) of classes;
  // per compartment its class (local to its core) and whether it emits.
  std::vector<EmitClass> classes;
  std::vector<ClassMessage> class_msgs;
  std::vector<std::uint32_t> class_begin, emit_class;
  std::vector<std::uint8_t> has_messages;
  std::vector<std::uint32_t> class_count;  // one core's spikes per class and lane
  // Per core x 3 x P: the synaptic ops, sparse ops and messages delivered
  // into the core at the next step (added when the emitters spike, moved to
  // the counters when they are delivered).
  std::vector<std::uint32_t> delivered;
  std::size_t n_emitters = 0;

  // Host spikes per (axon, lane), counts, double-buffered: fill receives
  // Send* calls (sent at the next step), the other is delivered next.
  std::vector<std::uint32_t> host_count[2];
  std::vector<std::uint32_t> host_axons[2];  // axons with a count in any lane
  std::size_t n_host_axons[2] = {0, 0};
  std::vector<std::uint8_t> host_listed[2];   // per axon: in host_axons
  std::vector<std::uint32_t> host_lane_size;  // per lane: spikes queued in fill
  std::uint32_t fill = 0;
  std::uint32_t host_cap = 0;

  // Delivery buckets (the plan's layout) of rows and their masks.
  std::vector<std::uint32_t> bucket_row, bucket_mask, group_count, active_groups;

  // Per lane (lane-major, so spans can be returned).
  std::vector<std::uint64_t> output_counts;       // lanes x outputs
  std::vector<std::uint8_t> last_output;          // lanes x outputs
  std::vector<std::uint64_t> layer_counts;        // (num_layers + 1) x P, lane-minor
  mutable std::vector<std::uint64_t> layer_view;  // lanes x num_layers
  // Counters, lane-minor: ((core * kNumCounters) + counter) * P + lane.
  std::vector<std::uint64_t> counters;

  std::uint64_t* counter(std::uint32_t core, Counter c) {
    return counters.data() + (std::size_t{core} * kNumCounters + Idx(c)) * P;
  }
  const std::uint64_t* counter(std::uint32_t core, Counter c) const {
    return counters.data() + (std::size_t{core} * kNumCounters + Idx(c)) * P;
  }

  Status CheckLane(std::uint32_t lane, const char* what) const {
    if (lane >= lanes) {
      return InvalidArgumentError(Cat(what, ": lane ", lane, " >= lanes (", lanes, ")"));
    }
    return OkStatus();
  }
  Status QueueAxon(std::uint32_t lane, std::uint32_t global_axon) {
    std::uint32_t* n = host_count[fill].data() + std::size_t{global_axon} * P;
    if (!host_listed[fill][global_axon]) {
      host_listed[fill][global_axon] = 1;
      host_axons[fill][n_host_axons[fill]++] = global_axon;
    }
    n[lane] += 1;
    host_lane_size[lane] += 1;
    counter(plan->axon_core[global_axon], Counter::kHostSpikesIn)[lane] += 1;
    return OkStatus();
  }
  Status HostFull(std::uint32_t lane, std::size_t wanted) const {
    return ResourceExhaustedError(Cat("host spikes for step ", step + 1, ": ", host_lane_size[lane],
                                      " + ", wanted, " exceeded max (", host_cap,
                                      ") per step. Raise EngineOptions.max_host_spikes_per_step."));
  }
  Status QueueHost(std::uint32_t lane, std::uint32_t core_id, std::uint32_t axon,
                   const char* what) {
    RETURN_IF_ERROR(CheckLane(lane, what));
    const CoreSlice* core = plan->FindCore(core_id);
    if (core == nullptr) {
      return InvalidArgumentError(Cat(what, ": core ", core_id, " does not exist"));
    }
    if (axon >= core->num_axons) {
      return InvalidArgumentError(Cat(what, ": axon ", axon, " >= core ", core_id,
                                      "'s num_input_axons (", core->num_axons, ")"));
    }
    if (host_lane_size[lane] >= host_cap) return HostFull(lane, 1);
    return QueueAxon(lane, core->axon_begin + axon);
  }

  template <typename Q>
  void Deliver(Q* qq);
  template <typename Q>
  void DeliverHost(Q* qq);
  void UpdateAndEmit();
  void EndStep();
};

template <typename Q>
void BatchEngine::State::Deliver(Q* qq) {
  const Engine::Impl& e = *plan;
  std::size_t n_active = 0;
  const std::uint32_t* const vm_first = e.vm_offset.data();
  for (std::size_t i = 0; i < n_emitters; ++i) {
    const std::uint32_t c = emitters[i];
    const std::uint32_t mask_at = static_cast<std::uint32_t>(std::size_t{c} * P);
    const std::uint8_t* m = spikes.data() + mask_at;
    for (std::uint32_t j = vm_first[c]; j < vm_first[c + 1]; ++j) {
      const EmittedMessage& vm = e.vms[j];
      touched[vm.core] = 1;
      if (vm.group != kNoGroup) {
        const std::uint32_t k = group_count[vm.group]++;
        if (k == 0) active_groups[n_active++] = vm.group;
        const std::uint32_t slot = e.bucket_begin[vm.group] + k;
        bucket_row[slot] = vm.row;
        bucket_mask[slot] = mask_at;
        continue;
      }
      const std::uint32_t a = vm.axon;
      for (std::uint32_t s = e.syn_offset[a]; s < e.syn_offset[a + 1]; ++s) {
        AddWeightMasked(qq + std::size_t{e.target[s]} * P, e.weight[s], m, P);
      }
    }
  }
  for (std::size_t i = 0; i < n_active; ++i) {
    const std::uint32_t g = active_groups[i];
    const engine_internal::DeliveryGroup& grp = e.groups[g];
    const std::uint32_t b = e.bucket_begin[g];
    if constexpr (sizeof(Q) == 2) {
      batch_add16(e.dense_weight.data(), bucket_row.data() + b, bucket_mask.data() + b,
                  spikes.data(), mask_scratch.data(), group_count[g], grp.len, P,
                  qq + std::size_t{grp.base} * P);
    } else {
      batch_add(dense_weight32.data(), bucket_row.data() + b, bucket_mask.data() + b, spikes.data(),
                mask_scratch.data(), group_count[g], grp.len, P, qq + std::size_t{grp.base} * P);
    }
    group_count[g] = 0;
  }
}

template <typename Q>
void BatchEngine::State::DeliverHost(Q* qq) {
  const Engine::Impl& e = *plan;
  const std::uint32_t pending = fill ^ 1;
  std::uint32_t* const counts = host_count[pending].data();
  for (std::size_t i = 0; i < n_host_axons[pending]; ++i) {
    const std::uint32_t a = host_axons[pending][i];
    std::uint32_t* n = counts + std::size_t{a} * P;
    const std::uint32_t core = e.axon_core[a];
    touched[core] = 1;
    AddScaled(counter(core, Counter::kSynapticOps), e.axon_ops[a], n, P);
    if (e.axon_sparse_ops[a] != 0) {
      AddScaled(counter(core, Counter::kSynapticOpsSparse), e.axon_sparse_ops[a], n, P);
    }
    AddScaled(counter(core, Counter::kMessagesIn), 1, n, P);
    const std::uint32_t g = e.axon_group[a];
    if (g != kNoGroup) {
      const engine_internal::DeliveryGroup& grp = e.groups[g];
      const std::int16_t* row = e.dense_weight.data() + e.dense_row[a];
      for (std::uint32_t j = 0; j < grp.len; ++j) {
        if (row[j] != 0) AddWeightScaled(qq + std::size_t{grp.base + j} * P, row[j], n, P);
      }
    } else {
      for (std::uint32_t s = e.syn_offset[a]; s < e.syn_offset[a + 1]; ++s) {
        AddWeightScaled(qq + std::size_t{e.target[s]} * P, e.weight[s], n, P);
      }
    }
    std::fill_n(n, P, 0);
    host_listed[pending][a] = 0;
  }
  n_host_axons[pending] = 0;
  static constexpr Counter kIn[3] = {Counter::kSynapticOps, Counter::kSynapticOpsSparse,
                                     Counter::kMessagesIn};
  for (std::uint32_t k = 0; k < touched.size(); ++k) {
    if (!touched[k]) continue;
    std::uint32_t* in = delivered.data() + std::size_t{k} * 3 * P;
    for (int i = 0; i < 3; ++i) {
      std::uint64_t* __restrict out = counter(k, kIn[i]);
      std::uint32_t* __restrict sum = in + std::size_t(i) * P;
      for (std::uint32_t b = 0; b < P; ++b) out[b] += sum[b];
      std::fill_n(sum, P, 0);
    }
  }
}

void BatchEngine::State::UpdateAndEmit() {
  const Engine::Impl& e = *plan;
  n_emitters = 0;
  for (std::uint32_t k = 0; k < e.cores.size(); ++k) {
    const CoreSlice& core = e.cores[k];
    const std::uint32_t n_comp = core.comp_end - core.comp_begin;
    std::uint64_t* barrier = counter(k, Counter::kBarrierSyncs);
    std::uint64_t* inactive = counter(k, Counter::kCompartmentUpdatesInactive);
    if (quiet[k] && !touched[k]) {
      for (std::uint32_t b = 0; b < P; ++b) {
        inactive[b] += n_comp;
        barrier[b] += 1;
      }
      continue;
    }
    touched[k] = 0;
    std::fill(active.begin(), active.end(), 0);
    const std::uint32_t class_first = class_begin[k];
    const std::uint32_t n_class = class_begin[k + 1] - class_first;
    std::fill_n(class_count.begin(), std::size_t{n_class} * P, 0);
    for (std::uint32_t r = core.run_begin; r < core.run_end; ++r) {
      const engine_internal::ProfileRun& run = e.runs[r];
      const engine_internal::Profile& p = e.profiles[run.profile];
      const std::size_t o = std::size_t{run.begin} * P;
      const std::uint32_t n = run.end - run.begin;
      const RunScan scan{run.begin,
                         emit_class.data() + run.begin,
                         has_messages.data() + run.begin,
                         class_count.data(),
                         active.data(),
                         emitters.data()};
      if (narrow) {
        n_emitters =
            UpdateRun(n, P, p.params, p.has_bias, q16.data() + o, u.data() + o, v.data() + o,
                      refractory.data() + o, spikes.data() + o, scan, n_emitters);
      } else {
        n_emitters = UpdateRun(n, P, p.params, p.has_bias, q.data() + o, u.data() + o, v.data() + o,
                               refractory.data() + o, spikes.data() + o, scan, n_emitters);
      }
    }
    std::uint32_t any_active = 0;
    std::uint64_t* act = counter(k, Counter::kCompartmentUpdatesActive);
    for (std::uint32_t b = 0; b < P; ++b) {
      any_active |= active[b];
      act[b] += active[b];
      inactive[b] += n_comp - active[b];
      barrier[b] += 1;
    }
    quiet[k] = any_active == 0 ? 1 : 0;
    ClassSinks sinks;
    sinks.counters = counters.data() + std::size_t{k} * kNumCounters * P;
    sinks.layer_counts = layer_counts.data();
    sinks.delivered = delivered.data();
    sinks.P = P;
    AccountClasses(classes.data() + class_first, n_class, class_count.data(), class_msgs.data(),
                   sinks);
  }
}

void BatchEngine::State::EndStep() {
  const Engine::Impl& e = *plan;
  const std::size_t outputs = e.output_compartment.size();
  for (std::size_t o = 0; o < outputs; ++o) {
    const std::uint8_t* f = spikes.data() + std::size_t{e.output_compartment[o]} * P;
    for (std::uint32_t b = 0; b < lanes; ++b) {
      const auto hit = static_cast<std::uint8_t>(f[b] & 1);
      last_output[b * outputs + o] = hit;
      output_counts[b * outputs + o] += hit;
    }
  }
  // Host spikes sent at this step are delivered at the next one.
  fill ^= 1;
  std::fill(host_lane_size.begin(), host_lane_size.end(), 0);
}

StatusOr<BatchEngine> BatchEngine::Create(const ir::Program& program, std::uint32_t lanes,
                                          const EngineOptions& options) {
  if (lanes == 0 || lanes > kMaxLanes) {
    return InvalidArgumentError(Cat("BatchEngine: lanes is ", lanes, "; expected 1..", kMaxLanes));
  }
  if (options.threads != 1 || options.context != nullptr) {
    return InvalidArgumentError(
        "BatchEngine steps all lanes on the calling thread: EngineOptions.threads must be 1 and "
        ".context null");
  }
  auto s = std::make_unique<State>();
  s->plan = std::make_unique<Engine::Impl>();
  RETURN_IF_ERROR(s->plan->Build(program, options));
  const Engine::Impl& e = *s->plan;
  s->batch_add = kernels::SelectBatchAdd(options.simd_path);
  s->lanes = lanes;
  const std::uint32_t quantum = kernels::kBatchLaneQuantum;
  s->P = (lanes + quantum - 1) / quantum * quantum;
  const std::size_t P = s->P;
  s->total_comp = static_cast<std::uint32_t>(e.u.size());
  s->total_axons = static_cast<std::uint32_t>(e.axon_core.size());
  const std::size_t comp = s->total_comp;
  s->narrow = options.arithmetic_mode == loihi::ArithmeticMode::kNengoLoihi;
  if (s->narrow) {
    s->q16.assign((comp + kRowPad) * P, 0);
  } else {
    s->q.assign((comp + kRowPad) * P, 0);
  }
  s->batch_add16 = kernels::SelectBatchAdd16(options.simd_path);
  s->u.assign(comp * P, 0);
  s->v.assign(comp * P, 0);
  s->refractory.assign(comp * P, 0);
  s->spikes.assign(comp * P, 0);
  s->quiet.assign(e.cores.size(), 0);
  s->touched.assign(e.cores.size(), 0);
  s->active.assign(P, 0);
  s->emitters.assign(comp, 0);
  std::size_t widest_bucket = 0;
  for (std::size_t g = 0; g < e.groups.size(); ++g) {
    widest_bucket = std::max<std::size_t>(widest_bucket, e.bucket_begin[g + 1] - e.bucket_begin[g]);
  }
  s->mask_scratch.assign(widest_bucket * P, 0);
  if (!s->narrow) s->dense_weight32.assign(e.dense_weight.begin(), e.dense_weight.end());
  s->class_begin.assign(e.cores.size() + 1, 0);
  s->emit_class.assign(comp, 0);
  s->has_messages.assign(comp, 0);
  std::uint32_t widest_classes = 0;
  for (std::size_t k = 0; k < e.cores.size(); ++k) {
    const std::size_t first = s->classes.size();
    for (std::uint32_t c = e.cores[k].comp_begin; c < e.cores[k].comp_end; ++c) {
      const EmitInfo& info = e.emit[c];
      const std::uint32_t vm_begin = e.vm_offset[c];
      const std::uint32_t vm_end = e.vm_offset[c + 1];
      const EmitClass ec{info.out_count, info.route, info.layer_slot, 0, vm_end - vm_begin};
      auto message = [&](std::uint32_t j) {
        const EmittedMessage& vm = e.vms[j];
        return ClassMessage{vm.core, vm.ops, vm.sparse_ops, vm.messages};
      };
      auto same = [&](const EmitClass& o) {
        if (!o.SameStatsAs(ec)) return false;
        for (std::uint32_t j = 0; j < vm_end - vm_begin; ++j) {
          if (!(s->class_msgs[o.msg_begin + j] == message(vm_begin + j))) return false;
        }
        return true;
      };
      std::size_t i = first;
      while (i < s->classes.size() && !same(s->classes[i])) ++i;
      if (i == s->classes.size()) {
        EmitClass added = ec;
        added.msg_begin = static_cast<std::uint32_t>(s->class_msgs.size());
        for (std::uint32_t j = vm_begin; j < vm_end; ++j) s->class_msgs.push_back(message(j));
        added.msg_end = static_cast<std::uint32_t>(s->class_msgs.size());
        s->classes.push_back(added);
      }
      s->emit_class[c] = static_cast<std::uint32_t>(i - first);
      s->has_messages[c] = e.vm_offset[c + 1] != e.vm_offset[c] ? 1 : 0;
    }
    s->class_begin[k + 1] = static_cast<std::uint32_t>(s->classes.size());
    widest_classes =
        std::max<std::uint32_t>(widest_classes, s->class_begin[k + 1] - s->class_begin[k]);
  }
  s->class_count.assign(std::size_t{widest_classes} * P, 0);
  s->delivered.assign(e.cores.size() * 3 * P, 0);
  for (auto& h : s->host_count) h.assign(std::size_t{s->total_axons} * P, 0);
  for (auto& h : s->host_axons) h.assign(s->total_axons, 0);
  for (auto& h : s->host_listed) h.assign(s->total_axons, 0);
  s->host_lane_size.assign(lanes, 0);
  s->host_cap = static_cast<std::uint32_t>(e.host.size());
  s->bucket_row.assign(e.bucket.size(), 0);
  s->bucket_mask.assign(e.bucket.size(), 0);
  s->group_count.assign(e.groups.size(), 0);
  s->active_groups.assign(e.groups.size(), 0);
  s->output_counts.assign(std::size_t{lanes} * e.num_outputs, 0);
  s->last_output.assign(std::size_t{lanes} * e.num_outputs, 0);
  s->layer_counts.assign((std::size_t{e.num_layers} + 1) * P, 0);
  s->layer_view.assign(std::size_t{lanes} * e.num_layers, 0);
  s->counters.assign(e.cores.size() * kNumCounters * P, 0);
  return BatchEngine(std::move(s));
}

BatchEngine::BatchEngine(std::unique_ptr<State> state) : state_(std::move(state)) {}
BatchEngine::BatchEngine(BatchEngine&&) noexcept = default;
BatchEngine& BatchEngine::operator=(BatchEngine&&) noexcept = default;
BatchEngine::~BatchEngine() = default;

std::uint32_t BatchEngine::lanes() const { return state_->lanes; }
std::uint32_t BatchEngine::padded_lanes() const { return state_->P; }

Status BatchEngine::SendInput(std::uint32_t lane, std::uint32_t input_index) {
  State& s = *state_;
  RETURN_IF_ERROR(s.CheckLane(lane, "SendInput"));
  const Engine::Impl& e = *s.plan;
  if (input_index >= e.num_inputs) {
    return InvalidArgumentError(
        Cat("SendInput: input ", input_index, " >= num_inputs (", e.num_inputs, ")"));
  }
  const std::uint32_t first = e.input_offset[input_index];
  const std::uint32_t n = e.input_offset[input_index + 1] - first;
  if (s.host_lane_size[lane] + n > s.host_cap) return s.HostFull(lane, n);
  for (std::uint32_t i = 0; i < n; ++i) RETURN_IF_ERROR(s.QueueAxon(lane, e.input_axon[first + i]));
  return OkStatus();
}

Status BatchEngine::SendHostSpike(std::uint32_t lane, std::uint32_t core_id, std::uint32_t axon) {
  return state_->QueueHost(lane, core_id, axon, "SendHostSpike");
}

Status BatchEngine::SendToAxon(std::uint32_t lane, std::uint32_t chip, std::uint32_t core_id,
                               std::uint32_t axon) {
  const CoreSlice* core = state_->plan->FindCore(core_id);
  if (core != nullptr && static_cast<int>(chip) != core->location.chip) {
    return InvalidArgumentError(
        Cat("SendToAxon: chip ", chip, " but core ", core_id, " is on chip ", core->location.chip));
  }
  return state_->QueueHost(lane, core_id, axon, "SendToAxon");
}

void BatchEngine::Step() {
  State& s = *state_;
  ++s.step;
  if (s.narrow) {
    s.Deliver(s.q16.data());
    s.DeliverHost(s.q16.data());
  } else {
    s.Deliver(s.q.data());
    s.DeliverHost(s.q.data());
  }
  s.UpdateAndEmit();
  s.EndStep();
}

std::uint32_t BatchEngine::current_step() const { return state_->step; }

std::span<const std::uint64_t> BatchEngine::output_spike_counts(std::uint32_t lane) const {
  const std::size_t n = state_->plan->num_outputs;
  return std::span<const std::uint64_t>(state_->output_counts).subspan(lane * n, n);
}
std::span<const std::uint8_t> BatchEngine::last_step_output_spikes(std::uint32_t lane) const {
  const std::size_t n = state_->plan->num_outputs;
  return std::span<const std::uint8_t>(state_->last_output).subspan(lane * n, n);
}
std::span<const std::uint64_t> BatchEngine::layer_spike_counts(std::uint32_t lane) const {
  const State& s = *state_;
  const std::size_t n = s.plan->num_layers;
  std::uint64_t* view = s.layer_view.data() + lane * n;
  for (std::size_t l = 0; l < n; ++l) view[l] = s.layer_counts[l * s.P + lane];
  return std::span<const std::uint64_t>(view, n);
}
void BatchEngine::AddLastStepSpikes(std::span<std::uint32_t> counts) const {
  const State& s = *state_;
  const std::size_t L = s.lanes;
  assert(counts.size() >= std::size_t{s.total_comp} * L);  // the header's contract
  if (counts.size() < std::size_t{s.total_comp} * L) return;
  // A core skipped as quiet keeps the spikes of its last update, which had
  // no active compartment and so no spike.
  for (std::size_t c = 0; c < s.total_comp; ++c) {
    const std::uint8_t* f = s.spikes.data() + c * s.P;
    std::uint32_t* out = counts.data() + c * L;
    for (std::size_t b = 0; b < L; ++b) out[b] += f[b] & 1u;
  }
}
void BatchEngine::ClearOutputCounts() {
  std::fill(state_->output_counts.begin(), state_->output_counts.end(), 0);
}
void BatchEngine::ClearLayerCounts() {
  std::fill(state_->layer_counts.begin(), state_->layer_counts.end(), 0);
}

Status BatchEngine::ResetCompartments(std::uint32_t lane, std::uint32_t core_id,
                                      std::uint32_t first, std::uint32_t count) {
  State& s = *state_;
  RETURN_IF_ERROR(s.CheckLane(lane, "ResetCompartments"));
  const CoreSlice* core = s.plan->FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("ResetCompartments: core ", core_id, " does not exist"));
  }
  const std::uint32_t n = core->comp_end - core->comp_begin;
  if (std::uint64_t{first} + count > n) {
    return InvalidArgumentError(Cat("ResetCompartments: compartments ", first, "+", count,
                                    " not within core ", core_id, "'s ", n, " compartments"));
  }
  const std::size_t P = s.P;
  for (std::uint32_t c = core->comp_begin + first; c < core->comp_begin + first + count; ++c) {
    s.u[c * P + lane] = 0;
    s.v[c * P + lane] = 0;
    s.refractory[c * P + lane] = 0;
  }
  const auto k = static_cast<std::uint32_t>(core - s.plan->cores.data());
  s.counter(k, Counter::kCompartmentsReset)[lane] += count;
  return OkStatus();
}

Status BatchEngine::ResetCompartmentsAllLanes(std::uint32_t core_id, std::uint32_t first,
                                              std::uint32_t count) {
  State& s = *state_;
  const CoreSlice* core = s.plan->FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("ResetCompartments: core ", core_id, " does not exist"));
  }
  const std::uint32_t n = core->comp_end - core->comp_begin;
  if (std::uint64_t{first} + count > n) {
    return InvalidArgumentError(Cat("ResetCompartments: compartments ", first, "+", count,
                                    " not within core ", core_id, "'s ", n, " compartments"));
  }
  const std::size_t P = s.P;
  const std::size_t b = (std::size_t{core->comp_begin} + first) * P;
  std::fill_n(s.u.begin() + b, std::size_t{count} * P, 0);
  std::fill_n(s.v.begin() + b, std::size_t{count} * P, 0);
  std::fill_n(s.refractory.begin() + b, std::size_t{count} * P, 0);
  const auto k = static_cast<std::uint32_t>(core - s.plan->cores.data());
  std::uint64_t* reset = s.counter(k, Counter::kCompartmentsReset);
  for (std::uint32_t l = 0; l < s.lanes; ++l) reset[l] += count;
  return OkStatus();
}

void BatchEngine::ResetState() {
  State& s = *state_;
  std::fill(s.q.begin(), s.q.end(), 0);
  std::fill(s.q16.begin(), s.q16.end(), 0);
  std::fill(s.u.begin(), s.u.end(), 0);
  std::fill(s.v.begin(), s.v.end(), 0);
  std::fill(s.refractory.begin(), s.refractory.end(), 0);
  std::fill(s.spikes.begin(), s.spikes.end(), 0);
  std::fill(s.quiet.begin(), s.quiet.end(), 0);
  std::fill(s.touched.begin(), s.touched.end(), 0);
  std::fill(s.delivered.begin(), s.delivered.end(), 0);
  s.n_emitters = 0;
  for (int i = 0; i < 2; ++i) {
    std::fill(s.host_count[i].begin(), s.host_count[i].end(), 0);
    s.n_host_axons[i] = 0;
    std::fill(s.host_listed[i].begin(), s.host_listed[i].end(), 0);
  }
  std::fill(s.host_lane_size.begin(), s.host_lane_size.end(), 0);
  std::fill(s.output_counts.begin(), s.output_counts.end(), 0);
  std::fill(s.last_output.begin(), s.last_output.end(), 0);
  std::fill(s.layer_counts.begin(), s.layer_counts.end(), 0);
  std::fill(s.counters.begin(), s.counters.end(), 0);
  s.step = 0;
}

bool BatchEngine::LaneAtRest(std::uint32_t lane) const {
  const State& s = *state_;
  if (lane >= s.lanes) return false;
  const std::size_t P = s.P;
  for (std::size_t c = 0; c < s.total_comp; ++c) {
    const std::size_t i = c * P + lane;
    const std::uint32_t qi = s.narrow ? s.q16[i] : s.q[i];
    if ((s.u[i] | s.v[i] | s.refractory[i]) != 0 || qi != 0) return false;
  }
  for (std::size_t i = 0; i < s.n_emitters; ++i) {
    if (s.spikes[std::size_t{s.emitters[i]} * P + lane] != 0) return false;
  }
  for (int h = 0; h < 2; ++h) {
    for (std::size_t i = 0; i < s.n_host_axons[h]; ++i) {
      if (s.host_count[h][std::size_t{s.host_axons[h][i]} * P + lane] != 0) return false;
    }
  }
  return true;
}

StatusOr<loihi::CompartmentState> BatchEngine::compartment_state(std::uint32_t lane,
                                                                 std::uint32_t core_id,
                                                                 std::uint32_t compartment) const {
  const State& s = *state_;
  RETURN_IF_ERROR(s.CheckLane(lane, "compartment_state"));
  const CoreSlice* core = s.plan->FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("compartment_state: core ", core_id, " does not exist"));
  }
  if (compartment >= core->comp_end - core->comp_begin) {
    return InvalidArgumentError(Cat("compartment_state: compartment ", compartment, " >= core ",
                                    core_id, "'s ", core->comp_end - core->comp_begin,
                                    " compartments"));
  }
  const std::size_t i = (std::size_t{core->comp_begin} + compartment) * s.P + lane;
  return loihi::CompartmentState{s.u[i], s.v[i], s.refractory[i]};
}

void BatchEngine::LaneCounters(std::uint32_t lane, std::span<CoreCounters> out) const {
  const State& s = *state_;
  const std::size_t n = std::min(out.size(), s.plan->cores.size());
  for (std::size_t k = 0; k < n; ++k) {
    out[k].core_id = s.plan->cores[k].id;
    for (std::size_t c = 0; c < kNumCounters; ++c) {
      out[k].value[c] = s.counters[(k * kNumCounters + c) * s.P + lane];
    }
  }
}

void BatchEngine::ResetCounters() {
  std::fill(state_->counters.begin(), state_->counters.end(), 0);
}

std::uint32_t BatchEngine::num_cores() const {
  return static_cast<std::uint32_t>(state_->plan->cores.size());
}
std::uint32_t BatchEngine::num_compartments() const { return state_->total_comp; }
std::uint32_t BatchEngine::num_inputs() const { return state_->plan->num_inputs; }
std::uint32_t BatchEngine::num_outputs() const { return state_->plan->num_outputs; }
std::uint32_t BatchEngine::num_layers() const { return state_->plan->num_layers; }

std::size_t BatchEngine::memory_bytes() const {
  const State& s = *state_;
  const Engine::Impl& e = *s.plan;
  auto b = [](const auto& vec) { return vec.capacity() * sizeof(vec[0]); };
  return sizeof(State) + b(s.q) + b(s.q16) + b(s.mask_scratch) + b(s.u) + b(s.v) + b(s.refractory) +
         b(s.spikes) + b(s.quiet) + b(s.touched) + b(s.active) + b(s.emitters) +
         b(s.dense_weight32) + b(s.classes) + b(s.class_msgs) + b(s.class_begin) + b(s.emit_class) +
         b(s.has_messages) + b(s.class_count) + b(s.delivered) + b(s.host_count[0]) +
         b(s.host_count[1]) + b(s.host_axons[0]) + b(s.host_axons[1]) + b(s.host_listed[0]) +
         b(s.host_listed[1]) + b(s.host_lane_size) + b(s.bucket_row) + b(s.bucket_mask) +
         b(s.group_count) + b(s.active_groups) + b(s.output_counts) + b(s.last_output) +
         b(s.layer_counts) + b(s.layer_view) + b(s.counters) + b(e.dense_weight) + b(e.weight) +
         b(e.target) + b(e.syn_offset) + b(e.vms) + b(e.vm_offset) + b(e.emit) + b(e.runs) +
         b(e.groups) + b(e.bucket_begin) + b(e.axon_core) + b(e.axon_group) + b(e.dense_row) +
         b(e.axon_ops) + b(e.axon_sparse_ops);
}

}  // namespace sddpg::runtime
