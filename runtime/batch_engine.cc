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

// Per compartment and lane, the update phase's flag byte: bit 0 spiked, bit 1
// the update was active (engine.h "choices").
constexpr std::uint32_t kSpiked = 1;
constexpr std::uint32_t kActive = 2;

// Phase (2) over n consecutive elements (compartments x lanes, lane-minor)
// sharing one profile: StepCompartment per element as UpdateRun in
// engine_step.cc does, in the step's 32-bit form (arithmetic.h: equal bit for
// bit, and 16 elements to a 512-bit vector instead of 8), one flat loop so
// it vectorises. Writes each element's flag byte. Q is the accumulator type:
// uint32 (the sum modulo 2^32, as the single-stream engine keeps it) or, for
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
template <typename Q, bool kRefractory, bool kInRange>
__attribute__((always_inline)) inline void UpdateLanesBody(
    std::size_t n, const loihi::StepParams& params, bool has_bias, Q* __restrict q,
    std::int32_t* __restrict u, std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
    std::uint32_t* __restrict flags) {
  const loihi::StepParams p = params;
  const std::uint32_t bias_active = has_bias ? kActive : 0;
  if (p.mode == loihi::ArithmeticMode::kLava) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::int32_t qw =
          static_cast<std::int32_t>(static_cast<std::uint32_t>(q[i]) << kQUnitShift);
      q[i] = 0;
      std::int32_t ui = u[i];
      std::int32_t vi = v[i];
      std::uint8_t ri = kRefractory ? refractory[i] : 0;
      const std::uint32_t act = ((qw | ui | vi | ri) != 0 ? kActive : 0) | bias_active;
      const bool spiked = loihi::StepLava32(qw, p, ui, vi, ri).spiked;
      flags[i] = act | (spiked ? kSpiked : 0u);
      u[i] = ui;
      v[i] = vi;
      if (kRefractory) refractory[i] = ri;
    }
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t qw = loihi::WrapSigned32(static_cast<std::uint32_t>(q[i]) << kQUnitShift,
                                                loihi::kQMagnitudeBits);
    q[i] = 0;
    std::int32_t ui = u[i];
    std::int32_t vi = v[i];
    std::uint8_t ri = kRefractory ? refractory[i] : 0;
    const std::uint32_t act = ((qw | ui | vi | ri) != 0 ? kActive : 0) | bias_active;
    const bool spiked = kInRange ? loihi::StepNengoLoihi32InRange(qw, p, ui, vi, ri).spiked
                                 : loihi::StepNengoLoihi32(qw, p, ui, vi, ri).spiked;
    flags[i] = act | (spiked ? kSpiked : 0u);
    u[i] = ui;
    v[i] = vi;
    if (kRefractory) refractory[i] = ri;
  }
}

template <typename Q>
__attribute__((always_inline)) inline void UpdateLanesDispatch(
    std::size_t n, const loihi::StepParams& params, bool has_bias, Q* __restrict q,
    std::int32_t* __restrict u, std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
    std::uint32_t* __restrict flags) {
  const bool in_range = loihi::VoltageSumFitsInt32(params);
  if (params.refract_hold == 0) {
    if (in_range) {
      UpdateLanesBody<Q, false, true>(n, params, has_bias, q, u, v, refractory, flags);
    } else {
      UpdateLanesBody<Q, false, false>(n, params, has_bias, q, u, v, refractory, flags);
    }
  } else if (in_range) {
    UpdateLanesBody<Q, true, true>(n, params, has_bias, q, u, v, refractory, flags);
  } else {
    UpdateLanesBody<Q, true, false>(n, params, has_bias, q, u, v, refractory, flags);
  }
}

SDDPG_BATCH_UPDATE_CLONES
void UpdateLanes(std::size_t n, const loihi::StepParams& params, bool has_bias,
                 std::uint32_t* __restrict q, std::int32_t* __restrict u,
                 std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
                 std::uint32_t* __restrict flags) {
  UpdateLanesDispatch(n, params, has_bias, q, u, v, refractory, flags);
}

SDDPG_BATCH_UPDATE_CLONES
void UpdateLanes(std::size_t n, const loihi::StepParams& params, bool has_bias,
                 std::uint16_t* __restrict q, std::int32_t* __restrict u,
                 std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
                 std::uint32_t* __restrict flags) {
  UpdateLanesDispatch(n, params, has_bias, q, u, v, refractory, flags);
}

// 16 lanes at a time, in explicit vectors (P is a multiple of 16, and the
// vectoriser would not know it).
typedef std::uint32_t U32x16 __attribute__((vector_size(64)));

// Always inlined, also in Debug builds: called from the multi-versioned
// ScanCore, an out-of-line call would pass the 64-byte vector by the
// baseline ABI (memory) to a caller compiled for AVX-512 (registers).
__attribute__((always_inline)) inline U32x16 LoadU32(const std::uint32_t* p) {
  U32x16 x;
  std::memcpy(&x, p, sizeof(x));
  return x;
}
__attribute__((always_inline)) inline void StoreU32(std::uint32_t* p, U32x16 x) {
  std::memcpy(p, &x, sizeof(x));
}

// counter[b] += value * n[b] for every lane.
inline void AddScaled(std::uint64_t* __restrict counter, std::uint32_t value,
                      const std::uint32_t* __restrict n, std::uint32_t lanes) {
  for (std::uint32_t b = 0; b < lanes; ++b) counter[b] += std::uint64_t{value} * n[b];
}

// q[b] += w & mask[b] (one sparse synapse, every lane).
template <typename Q>
inline void AddWeightMasked(Q* __restrict q, std::int16_t w, const std::uint32_t* __restrict mask,
                            std::uint32_t lanes) {
  const auto x = static_cast<std::uint32_t>(std::int32_t{w});
  for (std::uint32_t b = 0; b < lanes; ++b) q[b] = static_cast<Q>(q[b] + (x & mask[b]));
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

// After the update of one core's n compartments (flags, P lanes each):
// adds each lane's active updates to active[], each spiking compartment's
// spikes to its class's row of class_count, and appends the compartments
// that spiked in some lane and have messages to emitters (with their lane
// masks, 0 / ~0 per lane). Returns the new number of emitters.
// kVectors: P / 16 when it is a compile-time constant (the common lane
// counts), so the lanes' active counts stay in registers across the core's
// compartments; 0 for any P.
template <std::uint32_t kVectors>
__attribute__((always_inline)) inline std::size_t ScanCoreBody(
    const std::uint32_t* __restrict flags, std::uint32_t n, std::uint32_t P, std::uint32_t first,
    const std::uint32_t* __restrict emit_class, const std::uint8_t* __restrict has_messages,
    std::uint32_t* __restrict class_count, std::uint32_t* __restrict active,
    std::uint32_t* __restrict masks, std::uint32_t* __restrict emitters, std::size_t n_emitters) {
  const std::uint32_t vectors = kVectors != 0 ? kVectors : P / 16;
  if constexpr (kVectors != 0) P = kVectors * 16;
  U32x16 act[kVectors != 0 ? kVectors : 1] = {};
  for (std::uint32_t c = 0; c < n; ++c) {
    const std::uint32_t* f = flags + std::size_t{c} * P;
    U32x16 any = {};
    for (std::uint32_t v = 0; v < vectors; ++v) {
      const U32x16 x = LoadU32(f + 16 * v);
      if constexpr (kVectors != 0) {
        act[v] += x >> 1;
      } else {
        StoreU32(active + 16 * v, LoadU32(active + 16 * v) + (x >> 1));
      }
      any |= x;
    }
    std::uint64_t words[8];
    std::memcpy(words, &any, sizeof(words));
    const std::uint64_t all =
        words[0] | words[1] | words[2] | words[3] | words[4] | words[5] | words[6] | words[7];
    if ((all & 0x0000000100000001ull) == 0) continue;
    std::uint32_t* cc = class_count + std::size_t{emit_class[c]} * P;
    std::uint32_t* m = masks + n_emitters * P;
    for (std::uint32_t v = 0; v < vectors; ++v) {
      const U32x16 spiked = LoadU32(f + 16 * v) & 1u;
      StoreU32(cc + 16 * v, LoadU32(cc + 16 * v) + spiked);
      StoreU32(m + 16 * v, 0u - spiked);
    }
    if (has_messages[c]) emitters[n_emitters++] = first + c;
  }
  if constexpr (kVectors != 0) {
    for (std::uint32_t v = 0; v < kVectors; ++v) {
      StoreU32(active + 16 * v, LoadU32(active + 16 * v) + act[v]);
    }
  }
  return n_emitters;
}

SDDPG_BATCH_UPDATE_CLONES
std::size_t ScanCore(const std::uint32_t* __restrict flags, std::uint32_t n, std::uint32_t P,
                     std::uint32_t first, const std::uint32_t* __restrict emit_class,
                     const std::uint8_t* __restrict has_messages,
                     std::uint32_t* __restrict class_count, std::uint32_t* __restrict active,
                     std::uint32_t* __restrict masks, std::uint32_t* __restrict emitters,
                     std::size_t n_emitters) {
  switch (P) {
    case 32:
      return ScanCoreBody<2>(flags, n, P, first, emit_class, has_messages, class_count, active,
                             masks, emitters, n_emitters);
    case 64:
      return ScanCoreBody<4>(flags, n, P, first, emit_class, has_messages, class_count, active,
                             masks, emitters, n_emitters);
    case 128:
      return ScanCoreBody<8>(flags, n, P, first, emit_class, has_messages, class_count, active,
                             masks, emitters, n_emitters);
    default:
      return ScanCoreBody<0>(flags, n, P, first, emit_class, has_messages, class_count, active,
                             masks, emitters, n_emitters);
  }
}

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
  std::vector<std::uint32_t> bits_scratch32;  // the 16-bit kernel's
  std::vector<std::int32_t> u, v;
  std::vector<std::uint8_t> refractory;
  std::vector<std::uint32_t> flags;          // per element: kSpiked | kActive
  std::vector<std::uint8_t> quiet, touched;  // per core, over all lanes
  std::vector<std::uint32_t> active;         // P: one core's active updates per lane

  // The compartments (with emitted messages) that spiked in the last step
  // in at least one lane, and their lane masks (n x P, 0 or ~0).
  std::vector<std::uint32_t> emitters;
  std::vector<std::uint32_t> emit_mask;
  std::vector<std::uint16_t> bits_scratch;  // the kernel's: one bucket's masks as bits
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
    const std::uint32_t mask_at = static_cast<std::uint32_t>(i * P);
    const std::uint32_t* m = emit_mask.data() + mask_at;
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
                  emit_mask.data(), bits_scratch32.data(), group_count[g], grp.len, P,
                  qq + std::size_t{grp.base} * P);
    } else {
      batch_add(dense_weight32.data(), bucket_row.data() + b, bucket_mask.data() + b,
                emit_mask.data(), bits_scratch.data(), group_count[g], grp.len, P,
                qq + std::size_t{grp.base} * P);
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
    for (std::uint32_t r = core.run_begin; r < core.run_end; ++r) {
      const engine_internal::ProfileRun& run = e.runs[r];
      const engine_internal::Profile& p = e.profiles[run.profile];
      const std::size_t o = std::size_t{run.begin} * P;
      const std::size_t n = std::size_t{run.end - run.begin} * P;
      if (narrow) {
        UpdateLanes(n, p.params, p.has_bias, q16.data() + o, u.data() + o, v.data() + o,
                    refractory.data() + o, flags.data() + o);
      } else {
        UpdateLanes(n, p.params, p.has_bias, q.data() + o, u.data() + o, v.data() + o,
                    refractory.data() + o, flags.data() + o);
      }
    }
    const std::uint32_t class_first = class_begin[k];
    const std::uint32_t n_class = class_begin[k + 1] - class_first;
    std::fill_n(class_count.begin(), std::size_t{n_class} * P, 0);
    n_emitters =
        ScanCore(flags.data() + std::size_t{core.comp_begin} * P, n_comp, P, core.comp_begin,
                 emit_class.data() + core.comp_begin, has_messages.data() + core.comp_begin,
                 class_count.data(), active.data(), emit_mask.data(), emitters.data(), n_emitters);
    std::uint32_t any_active = 0;
    std::uint64_t* act = counter(k, Counter::kCompartmentUpdatesActive);
    for (std::uint32_t b = 0; b < P; ++b) {
      any_active |= active[b];
      act[b] += active[b];
      inactive[b] += n_comp - active[b];
      barrier[b] += 1;
    }
    quiet[k] = any_active == 0 ? 1 : 0;
    for (std::uint32_t i = 0; i < n_class; ++i) {
      const EmitClass& ec = classes[class_first + i];
      const std::uint32_t* cnt = class_count.data() + std::size_t{i} * P;
      AddCounts(counter(k, Counter::kSpikesOut), cnt, 1, P);
      AddCounts(counter(k, Counter::kMessagesOut), cnt, ec.out_count, P);
      AddCounts(counter(k, Counter::kHopsEastWest), cnt, ec.route.east_west, P);
      AddCounts(counter(k, Counter::kHopsNorthSouth), cnt, ec.route.north_south, P);
      AddCounts(counter(k, Counter::kHopsInterChip), cnt, ec.route.inter_chip, P);
      AddCounts(counter(k, Counter::kMessagesWithinTile), cnt, ec.route.within_tile, P);
      AddCounts(layer_counts.data() + std::size_t{ec.layer_slot} * P, cnt, 1, P);
      for (std::uint32_t j = ec.msg_begin; j < ec.msg_end; ++j) {
        const ClassMessage& msg = class_msgs[j];
        std::uint32_t* in = delivered.data() + std::size_t{msg.core} * 3 * P;
        AddCounts32(in, cnt, msg.ops, P);
        AddCounts32(in + P, cnt, msg.sparse_ops, P);
        AddCounts32(in + 2 * P, cnt, msg.messages, P);
      }
    }
  }
}

void BatchEngine::State::EndStep() {
  const Engine::Impl& e = *plan;
  const std::size_t outputs = e.output_compartment.size();
  for (std::size_t o = 0; o < outputs; ++o) {
    const std::uint32_t* f = flags.data() + std::size_t{e.output_compartment[o]} * P;
    for (std::uint32_t b = 0; b < lanes; ++b) {
      const auto hit = static_cast<std::uint8_t>(f[b] & kSpiked);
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
  s->flags.assign(comp * P, 0);
  s->quiet.assign(e.cores.size(), 0);
  s->touched.assign(e.cores.size(), 0);
  s->active.assign(P, 0);
  s->emitters.assign(comp, 0);
  s->emit_mask.assign(comp * P, 0);
  std::size_t widest_bucket = 0;
  for (std::size_t g = 0; g < e.groups.size(); ++g) {
    widest_bucket = std::max<std::size_t>(widest_bucket, e.bucket_begin[g + 1] - e.bucket_begin[g]);
  }
  if (s->narrow) {
    s->bits_scratch32.assign(widest_bucket * P / 2, 0);
  } else {
    s->bits_scratch.assign(widest_bucket * P / 16, 0);
    s->dense_weight32.assign(e.dense_weight.begin(), e.dense_weight.end());
  }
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
  // A core skipped as quiet keeps the flags of its last update, which had
  // no active compartment and so no spike.
  for (std::size_t c = 0; c < s.total_comp; ++c) {
    const std::uint32_t* f = s.flags.data() + c * s.P;
    std::uint32_t* out = counts.data() + c * L;
    for (std::size_t b = 0; b < L; ++b) out[b] += f[b] & kSpiked;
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
  std::fill(s.flags.begin(), s.flags.end(), 0);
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
    if (s.emit_mask[i * P + lane] != 0) return false;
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
  return sizeof(State) + b(s.q) + b(s.q16) + b(s.bits_scratch32) + b(s.u) + b(s.v) +
         b(s.refractory) + b(s.flags) + b(s.quiet) + b(s.touched) + b(s.active) + b(s.emitters) +
         b(s.emit_mask) + b(s.dense_weight32) + b(s.bits_scratch) + b(s.classes) + b(s.class_msgs) +
         b(s.class_begin) + b(s.emit_class) + b(s.has_messages) + b(s.class_count) +
         b(s.delivered) + b(s.host_count[0]) + b(s.host_count[1]) + b(s.host_axons[0]) +
         b(s.host_axons[1]) + b(s.host_listed[0]) + b(s.host_listed[1]) + b(s.host_lane_size) +
         b(s.bucket_row) + b(s.bucket_mask) + b(s.group_count) + b(s.active_groups) +
         b(s.output_counts) + b(s.last_output) + b(s.layer_counts) + b(s.layer_view) +
         b(s.counters) + b(e.dense_weight) + b(e.weight) + b(e.target) + b(e.syn_offset) +
         b(e.vms) + b(e.vm_offset) + b(e.emit) + b(e.runs) + b(e.groups) + b(e.bucket_begin) +
         b(e.axon_core) + b(e.axon_group) + b(e.dense_row) + b(e.axon_ops) + b(e.axon_sparse_ops);
}

}  // namespace sddpg::runtime
