#include "sddpg/runtime/engine.h"

#include <algorithm>
#include <cassert>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>

// The SIMD helpers below return vector types; GCC notes that their ABI would
// differ under other -m flags. They are internal and always inlined.
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace sddpg::runtime {
namespace {

template <typename... Args>
std::string Cat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}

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

// The delivery phase is the only loop that runs per synapse. Consecutive
// messages whose dense lists cover the same compartments (the common case:
// one source layer's spikes into one target core) are summed as a block,
// column chunk by column chunk, so each chunk of q stays in registers over
// the whole block: one weight load and one add per vector of synaptic ops
// instead of a load, add and store of q per message. Adds are unsigned: q is
// summed modulo 2^32 and StepCompartment wraps it to 22 bits.
//
// The block kernel exists three times: AVX-512 and AVX2 ones with intrinsics
// (GCC 12 lowers a generic int16 -> int32 widening into half-width pieces,
// which costs a third of the speed) and a portable one (GCC vector types,
// compiled for AVX2 and the x86-64 baseline by function multi-versioning).
// Create picks one at run time with __builtin_cpu_supports,
// so the default build runs on any x86-64 and still uses the widest vectors
// available. The update phase is multi-versioned the same way, with the
// vectoriser's cost model raised to "dynamic" (GCC's -O2 default, "very
// cheap", refuses any loop that needs an epilogue).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define SDDPG_X86_DISPATCH 1
#define SDDPG_BLOCK_CLONES __attribute__((target_clones("avx2", "default")))
#define SDDPG_UPDATE_CLONES                                             \
  __attribute__((optimize("tree-vectorize", "vect-cost-model=dynamic"), \
                 target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define SDDPG_X86_DISPATCH 0
#define SDDPG_BLOCK_CLONES
#define SDDPG_UPDATE_CLONES
#endif

typedef std::uint32_t U32x8 __attribute__((vector_size(32)));
typedef std::int32_t I32x8 __attribute__((vector_size(32)));
typedef std::int16_t I16x8 __attribute__((vector_size(16)));

// Every SynapticInput is a multiple of 2^kWeightAlignShift, and divided by it
// fits int16 (|w * 2^7| <= 32768). So the weights are stored as int16 in
// units of 2^6 (half the bytes of the int32 inputs: delivery is bound by
// reading them), q accumulates in those units, and the update shifts q back
// before StepCompartment wraps it. Modulo 2^32 this is the exact sum x 2^6,
// and the 22-bit wrap only sees the low bits, so the result is identical.
// Create checks the division is exact for every weight.
constexpr int kQUnitShift = loihi::kWeightAlignShift;

// Adds rows[0..count) of len int16 weights each (w + rows[r]) into qq[0..len).
using BlockAddFn = void (*)(const std::int16_t* __restrict w, const std::uint32_t* rows,
                            std::size_t count, std::uint32_t len, std::uint32_t* __restrict qq);

__attribute__((always_inline)) inline U32x8 Widen8(const std::int16_t* p) {
  I16x8 x;
  std::memcpy(&x, p, sizeof(x));
  return reinterpret_cast<U32x8>(__builtin_convertvector(x, I32x8));
}

SDDPG_BLOCK_CLONES
void BlockAddPortable(const std::int16_t* __restrict w, const std::uint32_t* rows,
                      std::size_t count, std::uint32_t len, std::uint32_t* __restrict qq) {
  std::uint32_t j = 0;
  for (; j + 32 <= len; j += 32) {
    U32x8 a0, a1, a2, a3;
    std::memcpy(&a0, qq + j, sizeof(a0));
    std::memcpy(&a1, qq + j + 8, sizeof(a1));
    std::memcpy(&a2, qq + j + 16, sizeof(a2));
    std::memcpy(&a3, qq + j + 24, sizeof(a3));
    for (std::size_t r = 0; r < count; ++r) {
      const std::int16_t* row = w + rows[r] + j;
      a0 += Widen8(row);
      a1 += Widen8(row + 8);
      a2 += Widen8(row + 16);
      a3 += Widen8(row + 24);
    }
    std::memcpy(qq + j, &a0, sizeof(a0));
    std::memcpy(qq + j + 8, &a1, sizeof(a1));
    std::memcpy(qq + j + 16, &a2, sizeof(a2));
    std::memcpy(qq + j + 24, &a3, sizeof(a3));
  }
  for (; j < len; ++j) {
    std::uint32_t acc = qq[j];
    for (std::size_t r = 0; r < count; ++r) acc += static_cast<std::uint32_t>(w[rows[r] + j]);
    qq[j] = acc;
  }
}

#if SDDPG_X86_DISPATCH
// GCC 12's _mm512_cvtepi16_epi32 trips a false -Wmaybe-uninitialized on the
// undefined source vector it passes internally.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f"))) void BlockAddAvx512(const std::int16_t* __restrict w,
                                                       const std::uint32_t* rows, std::size_t count,
                                                       std::uint32_t len,
                                                       std::uint32_t* __restrict qq) {
  auto widen = [](const std::int16_t* p) __attribute__((target("avx512f"))) {
    return _mm512_cvtepi16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  };
  std::uint32_t j = 0;
  for (; j + 64 <= len; j += 64) {
    __m512i a0 = _mm512_loadu_si512(qq + j);
    __m512i a1 = _mm512_loadu_si512(qq + j + 16);
    __m512i a2 = _mm512_loadu_si512(qq + j + 32);
    __m512i a3 = _mm512_loadu_si512(qq + j + 48);
    for (std::size_t r = 0; r < count; ++r) {
      const std::int16_t* row = w + rows[r] + j;
      a0 = _mm512_add_epi32(a0, widen(row));
      a1 = _mm512_add_epi32(a1, widen(row + 16));
      a2 = _mm512_add_epi32(a2, widen(row + 32));
      a3 = _mm512_add_epi32(a3, widen(row + 48));
    }
    _mm512_storeu_si512(qq + j, a0);
    _mm512_storeu_si512(qq + j + 16, a1);
    _mm512_storeu_si512(qq + j + 32, a2);
    _mm512_storeu_si512(qq + j + 48, a3);
  }
  for (; j + 16 <= len; j += 16) {
    __m512i a = _mm512_loadu_si512(qq + j);
    for (std::size_t r = 0; r < count; ++r) a = _mm512_add_epi32(a, widen(w + rows[r] + j));
    _mm512_storeu_si512(qq + j, a);
  }
  for (; j < len; ++j) {
    std::uint32_t acc = qq[j];
    for (std::size_t r = 0; r < count; ++r) acc += static_cast<std::uint32_t>(w[rows[r] + j]);
    qq[j] = acc;
  }
}
__attribute__((target("avx2"))) void BlockAddAvx2(const std::int16_t* __restrict w,
                                                  const std::uint32_t* rows, std::size_t count,
                                                  std::uint32_t len, std::uint32_t* __restrict qq) {
  auto widen = [](const std::int16_t* p) __attribute__((target("avx2"))) {
    return _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  };
  auto load = [](const std::uint32_t* p) __attribute__((target("avx2"))) {
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  };
  auto store = [](std::uint32_t * p, __m256i x) __attribute__((target("avx2"))) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), x);
  };
  std::uint32_t j = 0;
  for (; j + 32 <= len; j += 32) {
    __m256i a0 = load(qq + j);
    __m256i a1 = load(qq + j + 8);
    __m256i a2 = load(qq + j + 16);
    __m256i a3 = load(qq + j + 24);
    for (std::size_t r = 0; r < count; ++r) {
      const std::int16_t* row = w + rows[r] + j;
      a0 = _mm256_add_epi32(a0, widen(row));
      a1 = _mm256_add_epi32(a1, widen(row + 8));
      a2 = _mm256_add_epi32(a2, widen(row + 16));
      a3 = _mm256_add_epi32(a3, widen(row + 24));
    }
    store(qq + j, a0);
    store(qq + j + 8, a1);
    store(qq + j + 16, a2);
    store(qq + j + 24, a3);
  }
  for (; j + 8 <= len; j += 8) {
    __m256i a = load(qq + j);
    for (std::size_t r = 0; r < count; ++r) a = _mm256_add_epi32(a, widen(w + rows[r] + j));
    store(qq + j, a);
  }
  for (; j < len; ++j) {
    std::uint32_t acc = qq[j];
    for (std::size_t r = 0; r < count; ++r) acc += static_cast<std::uint32_t>(w[rows[r] + j]);
    qq[j] = acc;
  }
}
#pragma GCC diagnostic pop
#endif

BlockAddFn SelectBlockAdd(SimdPath path) {
#if SDDPG_X86_DISPATCH
  if (path == SimdPath::kAuto && __builtin_cpu_supports("avx512f")) return &BlockAddAvx512;
  if (path != SimdPath::kPortable && __builtin_cpu_supports("avx2")) return &BlockAddAvx2;
#endif
  (void)path;
  return &BlockAddPortable;
}

// Dense lists of the same target range and length form one delivery group:
// every message into a group is summed by one BlockAdd call. The compiled
// program gives each source an excitatory and an inhibitory list per target
// core, so a spike's messages alternate between groups and only a bucketing
// of the whole step's messages (addition modulo 2^32 commutes, so the order
// of delivery cannot change q) lets the block kernel see more than one row.
struct DeliveryGroup {
  std::uint32_t base = 0;  // first target compartment (global)
  std::uint32_t len = 0;   // padded row length, a multiple of kRowPad
  std::uint32_t core = 0;  // core index
};

// Dense rows are zero-padded to whole vectors so the kernels never run their
// scalar tails; q has kRowPad slack entries past the last compartment, and
// adding the padding's zeros to a neighbour's q leaves it unchanged.
constexpr std::uint32_t kRowPad = 16;
constexpr std::uint32_t kNoGroup = 0xFFFFFFFFu;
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

struct DeliveryTables {
  const std::uint32_t* syn_offset;       // per global axon, +1 (sparse lists)
  const std::uint32_t* axon_group;       // per global axon: group, or kNoGroup if sparse
  const std::uint32_t* dense_row;        // per global axon: its row in dense_weight
  const std::uint32_t* axon_core;        // per global axon: core index
  const std::uint32_t* axon_ops;         // per global axon: its list's length
  const std::uint32_t* axon_sparse_ops;  // per global axon: its length if Sparse-encoded, else 0
  const std::int16_t* weight;            // per synapse: SynapticInput / 2^6
  const std::uint32_t* target;           // per synapse: global compartment
  const std::int16_t* dense_weight;      // padded dense rows
  const DeliveryGroup* groups;
  std::uint32_t* group_count;         // per group, all zero between steps
  const EmittedMessage* vms;          // what pending[0, n_emitted) index
  const std::uint32_t* bucket_begin;  // per group: its slice of bucket
  std::uint32_t* bucket;              // messages filed by group
  std::uint32_t* active;              // scratch: groups with messages this step
  std::uint32_t* rows;                // scratch, one entry per message
  std::uint8_t* touched;              // per core: set when a message arrives
  BlockAddFn block_add;
};

// Adds one message's list to q (host spikes, and every sparse list).
inline void DeliverOne(std::uint32_t a, const DeliveryTables& t, std::uint32_t* __restrict q,
                       CoreCounters* __restrict counters) {
  const std::uint32_t core = t.axon_core[a];
  t.touched[core] = 1;
  CoreCounters& cc = counters[core];
  cc.value[Idx(Counter::kSynapticOps)] += t.axon_ops[a];
  cc.value[Idx(Counter::kSynapticOpsSparse)] += t.axon_sparse_ops[a];
  cc.value[Idx(Counter::kMessagesIn)] += 1;
  const std::uint32_t g = t.axon_group[a];
  if (g != kNoGroup) {
    const DeliveryGroup& grp = t.groups[g];
    t.block_add(t.dense_weight, t.dense_row + a, 1, grp.len, q + grp.base);
    return;
  }
  const std::uint32_t begin = t.syn_offset[a];
  const std::uint32_t len = t.syn_offset[a + 1] - begin;
  const std::int16_t* __restrict w = t.weight + begin;
  const std::uint32_t* __restrict tg = t.target + begin;
  for (std::uint32_t i = 0; i < len; ++i) q[tg[i]] += static_cast<std::uint32_t>(w[i]);
}

// messages[0, n_emitted) were emitted by compartments, [n_emitted, n) by the
// host. Each compartment spikes at most once a step, so the emitted messages
// into group g are at most the output-axon entries that target it: that is
// the size of g's bucket, and one pass files every message without a count
// pass first. Host spikes (few, and unbounded per axon) go one by one.
void DeliverMessages(const std::uint32_t* __restrict messages, std::size_t n_emitted, std::size_t n,
                     const DeliveryTables& t, std::uint32_t* __restrict q,
                     CoreCounters* __restrict counters) {
  std::uint32_t* __restrict rows = t.rows;
  std::uint32_t* __restrict count = t.group_count;
  std::uint32_t* __restrict bucket = t.bucket;
  const std::uint32_t* __restrict bucket_begin = t.bucket_begin;
  std::uint32_t* __restrict active = t.active;
  std::size_t n_active = 0;
  for (std::size_t m = 0; m < n_emitted; ++m) {
    const std::uint32_t v = messages[m];
    const std::uint32_t g = t.vms[v].group;
    if (g == kNoGroup) {
      DeliverOne(t.vms[v].axon, t, q, counters);
      continue;
    }
    const std::uint32_t c = count[g]++;
    if (c == 0) active[n_active++] = g;
    bucket[bucket_begin[g] + c] = v;
  }
  for (std::size_t i = 0; i < n_active; ++i) {
    const std::uint32_t g = active[i];
    const DeliveryGroup& grp = t.groups[g];
    const std::uint32_t c = count[g];
    count[g] = 0;
    const std::uint32_t* __restrict in = bucket + bucket_begin[g];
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
    t.block_add(t.dense_weight, rows, c, grp.len, q + grp.base);
  }
  for (std::size_t m = n_emitted; m < n; ++m) DeliverOne(messages[m], t, q, counters);
}

// Phase (2) over a run of compartments sharing one profile, with the
// profile's parameters loop-invariant so the loop vectorises. Inactive
// compartments (see engine.h) go through StepCompartment too: it leaves their
// all-zero state unchanged, and computing it is cheaper than a branch.
// Writes 1 to spiked[i] for each compartment that spiked; returns the number
// of active updates.
SDDPG_UPDATE_CLONES
std::uint32_t UpdateRun(std::uint32_t n, const loihi::StepParams& params, bool has_bias,
                        std::uint32_t* __restrict q, std::int32_t* __restrict u,
                        std::int32_t* __restrict v, std::uint8_t* __restrict refractory,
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
      std::uint8_t ri = refractory[i];
      active += ((qw | ui | vi | ri) != 0) | has_bias;
      spiked[i] = loihi::StepLava(qw, p, ui, vi, ri).spiked ? 1 : 0;
      u[i] = ui;
      v[i] = vi;
      refractory[i] = ri;
    }
    return active;
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::int32_t qw = loihi::WrapQ(static_cast<std::int32_t>(q[i] << kQUnitShift));
    q[i] = 0;
    std::int32_t ui = u[i];
    std::int32_t vi = v[i];
    std::uint8_t ri = refractory[i];
    active += ((qw | ui | vi | ri) != 0) | has_bias;
    spiked[i] = loihi::StepNengoLoihi(qw, p, ui, vi, ri).spiked ? 1 : 0;
    u[i] = ui;
    v[i] = vi;
    refractory[i] = ri;
  }
  return active;
}

// Writes the indices c in [begin, end) with fired[c] != 0 to out, in order;
// returns how many. Branch-free per compartment (firing is too irregular for a
// branch to predict), skipping 8 silent compartments at a time.
std::size_t CompactSpikes(const std::uint8_t* __restrict fired, std::uint32_t begin,
                          std::uint32_t end, std::uint32_t* __restrict out) {
  std::size_t n = 0;
  std::uint32_t c = begin;
  for (; c + 8 <= end; c += 8) {
    std::uint64_t word;
    std::memcpy(&word, fired + c, sizeof(word));
    if (word == 0) continue;
    for (std::uint32_t i = 0; i < 8; ++i) {
      out[n] = c + i;
      n += fired[c + i];
    }
  }
  for (; c < end; ++c) {
    out[n] = c;
    n += fired[c];
  }
  return n;
}

}  // namespace

struct Engine::Impl {
  EngineOptions options;
  BlockAddFn block_add = nullptr;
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
  std::vector<EmitInfo> emit;
  std::vector<std::uint32_t> last_spike_step;  // 0 = never
  std::vector<Profile> profiles;
  std::vector<std::uint32_t> out_target;  // global axon per output-axon entry

  // Input axons and synapses, global index.
  std::vector<std::uint32_t> syn_offset;       // +1
  std::vector<std::uint32_t> axon_group;       // kNoGroup for sparse lists
  std::vector<std::uint32_t> dense_row;        // offset into dense_weight
  std::vector<std::uint32_t> axon_ops;         // list length per axon
  std::vector<std::uint32_t> axon_sparse_ops;  // list length per Sparse-encoded axon, else 0
  std::vector<std::uint32_t> axon_core;
  std::vector<std::int16_t> weight;
  std::vector<std::uint32_t> target;
  std::vector<std::int16_t> dense_weight;  // dense rows padded to kRowPad
  std::vector<DeliveryGroup> groups;
  std::vector<std::uint32_t> group_count;
  std::vector<std::uint32_t> bucket_begin;
  std::vector<std::uint32_t> vm_offset;  // per compartment +1: its emitted messages
  std::vector<EmittedMessage> vms;
  std::vector<std::uint32_t> bucket;
  std::vector<std::uint32_t> active_groups;

  // Ports.
  std::vector<std::uint32_t> input_offset;  // +1
  std::vector<std::uint32_t> input_axon;
  std::vector<std::uint32_t> output_compartment;

  // Queues, allocated to their maximum at Create; *_size is the used part.
  std::vector<std::uint32_t> pending;  // messages for the next step
  std::vector<std::uint32_t> rows;     // delivery scratch, as large as pending
  std::size_t pending_size = 0;
  std::size_t pending_emitted = 0;  // pending[0, pending_emitted) came from compartments
  std::vector<std::uint32_t> host;  // host spikes sent at the next step
  std::size_t host_size = 0;
  std::vector<std::uint32_t> spikes;  // compartments that spiked last step
  std::size_t spikes_size = 0;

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

  void Step();
};

void Engine::Impl::Step() {
  const std::uint32_t s = ++step;

  // (1) deliver the messages sent at step s-1.
  const DeliveryTables tables{syn_offset.data(),   axon_group.data(),  dense_row.data(),
                              axon_core.data(),    axon_ops.data(),    axon_sparse_ops.data(),
                              weight.data(),       target.data(),      dense_weight.data(),
                              groups.data(),       group_count.data(), vms.data(),
                              bucket_begin.data(), bucket.data(),      active_groups.data(),
                              rows.data(),         touched.data(),     block_add};
  DeliverMessages(pending.data(), pending_emitted, pending_size, tables, q.data(), counters.data());

  // (2) update and (3) emit, core by core. Sizes and counters live in locals
  // so that stores through the array pointers cannot force them to memory.
  std::int32_t* const uu = u.data();
  std::int32_t* const vv = v.data();
  std::uint8_t* const rr = refractory.data();
  std::uint32_t* const qq = q.data();
  std::uint8_t* const fired = spiked.data();
  std::uint32_t* const sp = spikes.data();
  std::uint32_t* const out = pending.data();
  const EmitInfo* const emits = emit.data();
  const std::uint32_t* const vm_first = vm_offset.data();
  std::uint32_t* const last_spike = last_spike_step.data();
  std::uint64_t* const layer_count = layer_counts.data();
  std::size_t n_spikes = 0;
  std::size_t n_out = 0;
  for (std::size_t k = 0; k < cores.size(); ++k) {
    const CoreSlice core = cores[k];
    CoreCounters& cc = counters[k];
    if (quiet[k] && !touched[k]) {
      cc.value[Idx(Counter::kCompartmentUpdatesInactive)] += core.comp_end - core.comp_begin;
      cc.value[Idx(Counter::kBarrierSyncs)] += 1;
      continue;
    }
    touched[k] = 0;
    std::uint64_t active = 0;
    for (std::uint32_t r = core.run_begin; r < core.run_end; ++r) {
      const ProfileRun& run = runs[r];
      const Profile& p = profiles[run.profile];
      const std::uint32_t b = run.begin;
      active +=
          UpdateRun(run.end - b, p.params, p.has_bias, qq + b, uu + b, vv + b, rr + b, fired + b);
    }
    const std::size_t first_spike = n_spikes;
    n_spikes += CompactSpikes(fired, core.comp_begin, core.comp_end, sp + n_spikes);
    std::uint64_t messages = 0;
    RouteTotals hops;
    for (std::size_t i = first_spike; i < n_spikes; ++i) {
      const std::uint32_t c = sp[i];
      last_spike[c] = s;
      const EmitInfo& info = emits[c];
      layer_count[info.layer_slot] += 1;
      const std::uint32_t vb = vm_first[c];
      const std::uint32_t vn = vm_first[c + 1] - vb;
      for (std::uint32_t j = 0; j < vn; ++j) out[n_out + j] = vb + j;
      n_out += vn;
      messages += info.out_count;
      const RouteTotals& rt = info.route;
      hops.east_west += rt.east_west;
      hops.north_south += rt.north_south;
      hops.inter_chip += rt.inter_chip;
      hops.within_tile += rt.within_tile;
    }
    quiet[k] = active == 0 ? 1 : 0;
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

  for (std::size_t o = 0; o < output_compartment.size(); ++o) {
    const std::uint8_t hit = last_spike[output_compartment[o]] == s ? 1 : 0;
    last_output[o] = hit;
    output_counts[o] += hit;
  }

  // Host spikes sent at step s travel with the spikes emitted at step s.
  std::memcpy(out + n_out, host.data(), host_size * sizeof(std::uint32_t));
  n_out += host_size;
  pending_emitted = n_out - host_size;
  host_size = 0;
  pending_size = n_out;
  spikes_size = n_spikes;
}

// ------------------------------------------------------------------ Create

StatusOr<Engine> Engine::Create(const ir::Program& program, const EngineOptions& options) {
  RETURN_IF_ERROR(ir::ValidateProgram(program));
  auto impl = std::make_unique<Impl>();
  Impl& e = *impl;
  e.options = options;
  e.block_add = SelectBlockAdd(options.simd_path);
  e.num_inputs = program.num_inputs;
  e.num_outputs = program.num_outputs;
  e.num_layers = static_cast<std::uint32_t>(program.layers.size());

  // Totals, checked to fit the 32-bit indices of the flat tables.
  std::uint64_t total_comp = 0;
  std::uint64_t total_axons = 0;
  std::uint64_t total_syn = 0;
  std::uint64_t total_out = 0;
  std::uint64_t total_profiles = 0;
  for (const auto& c : program.cores) {
    total_comp += c->num_compartments;
    total_axons += c->num_input_axons;
    total_syn += c->synapses.size();
    total_out += c->out_axons.size();
    total_profiles += c->profiles.size();
  }
  std::uint64_t host_cap = options.max_host_spikes_per_step;
  if (host_cap == 0) host_cap = std::max<std::uint64_t>(64, total_axons);
  constexpr std::uint64_t kMax32 = 0xFFFFFFF0u;
  if (total_comp > kMax32 || total_axons > kMax32 || total_syn > kMax32 ||
      total_out + host_cap > kMax32 || total_profiles > kMax32) {
    return ResourceExhaustedError(Cat("program too large for the engine's 32-bit tables (",
                                      total_comp, " compartments, ", total_axons, " input axons, ",
                                      total_syn, " synapses, ", total_out, " output axons)"));
  }

  if (options.weight_exp_rounding == loihi::WeightExpRounding::kPerAccumulatedSum) {
    for (const auto& c : program.cores) {
      for (std::size_t a = 0; a < c->axon_format.size(); ++a) {
        if (c->axon_format[a].weight_exp() < 0) {
          return UnimplementedError(
              Cat("core ", c->id, ": input axon ", a, ": weight_exp ",
                  static_cast<int>(c->axon_format[a].weight_exp()),
                  " < 0 with WeightExpRounding::kPerAccumulatedSum (Lava) is not implemented; "
                  "use kPerSynapse (nengo-loihi)"));
        }
      }
    }
  }

  // Core slices and the id lookup.
  std::set<std::tuple<int, int, int>> tiles;
  std::uint32_t comp = 0;
  std::uint32_t axon = 0;
  for (std::size_t k = 0; k < program.cores.size(); ++k) {
    const lnet::CoreT& c = *program.cores[k];
    CoreSlice s;
    s.id = c.id;
    s.location = {c.location->chip(), c.location->tile_x(), c.location->tile_y(),
                  c.location->core_in_tile()};
    s.comp_begin = comp;
    s.comp_end = comp + c.num_compartments;
    s.axon_begin = axon;
    s.num_axons = c.num_input_axons;
    comp = s.comp_end;
    axon += c.num_input_axons;
    e.cores.push_back(s);
    e.id_to_index.emplace_back(c.id, static_cast<std::uint32_t>(k));
    tiles.emplace(s.location.chip, s.location.tile_x, s.location.tile_y);
  }
  std::sort(e.id_to_index.begin(), e.id_to_index.end());
  e.tiles_in_use = static_cast<std::uint32_t>(tiles.size());

  e.u.assign(total_comp, 0);
  e.v.assign(total_comp, 0);
  e.refractory.assign(total_comp, 0);
  e.q.assign(total_comp + kRowPad, 0);
  e.last_spike_step.assign(total_comp, 0);
  e.emit.reserve(total_comp);
  e.spiked.assign(total_comp, 0);
  e.out_target.reserve(total_out);
  e.profiles.reserve(total_profiles);
  e.syn_offset.reserve(total_axons + 1);
  e.syn_offset.push_back(0);
  e.axon_group.reserve(total_axons);
  e.dense_row.reserve(total_axons);
  e.axon_ops.reserve(total_axons);
  e.axon_sparse_ops.reserve(total_axons);
  // (base, padded length) -> group index.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> group_index;
  std::vector<std::int16_t> units_scratch;
  std::vector<bool> seen_scratch;
  e.axon_core.reserve(total_axons);
  e.weight.reserve(total_syn);
  e.target.reserve(total_syn);

  for (std::size_t k = 0; k < program.cores.size(); ++k) {
    const lnet::CoreT& c = *program.cores[k];
    const CoreSlice& slice = e.cores[k];

    const auto profile_base = static_cast<std::uint32_t>(e.profiles.size());
    for (std::size_t p = 0; p < c.profiles.size(); ++p) {
      auto params =
          loihi::MakeStepParams(ir::ToModelProfile(c.profiles[p]), options.arithmetic_mode);
      if (!params.ok()) {
        return params.status().WithContext(Cat("core ", c.id, " profile ", p));
      }
      e.profiles.push_back({*params, params->bias != 0});
    }

    e.cores[k].run_begin = static_cast<std::uint32_t>(e.runs.size());
    for (std::uint32_t i = 0; i < c.num_compartments; ++i) {
      const std::uint32_t profile = profile_base + c.compartment_profile[i];
      if (i == 0 || e.runs.back().profile != profile) {
        e.runs.push_back({slice.comp_begin + i, slice.comp_begin + i, profile});
      }
      e.runs.back().end += 1;
      EmitInfo info;
      info.out_begin = static_cast<std::uint32_t>(e.out_target.size());
      info.layer_slot = e.num_layers;
      RouteTotals& r = info.route;
      for (std::uint32_t j = c.out_axon_offset[i]; j < c.out_axon_offset[i + 1]; ++j) {
        const lnet::AxonTarget& t = c.out_axons[j];
        const CoreSlice* dst = e.FindCore(t.core());
        assert(dst != nullptr);  // ValidateProgram checked every reference
        e.out_target.push_back(dst->axon_begin + t.axon());
        const int dx = std::abs(dst->location.tile_x - slice.location.tile_x);
        const int dy = std::abs(dst->location.tile_y - slice.location.tile_y);
        if (dst->location.chip != slice.location.chip) {
          r.inter_chip += 1;
        } else if (dx == 0 && dy == 0) {
          r.within_tile += 1;
        }
        r.east_west += static_cast<std::uint32_t>(dx);
        r.north_south += static_cast<std::uint32_t>(dy);
      }
      info.out_count = static_cast<std::uint32_t>(e.out_target.size()) - info.out_begin;
      e.emit.push_back(info);
    }
    e.cores[k].run_end = static_cast<std::uint32_t>(e.runs.size());

    for (std::uint32_t a = 0; a < c.num_input_axons; ++a) {
      const lnet::SynapseFormat& f = c.axon_format[a];
      const std::uint32_t first = c.axon_synapse_offset[a];
      const std::uint32_t end = c.axon_synapse_offset[a + 1];
      e.axon_core.push_back(static_cast<std::uint32_t>(k));
      e.axon_ops.push_back(end - first);
      e.axon_sparse_ops.push_back(f.encoding() == lnet::SynapseEncoding::Sparse ? end - first : 0);
      // The list's weights in SynapticInput units and its target range.
      std::uint32_t lo = std::numeric_limits<std::uint32_t>::max();
      std::uint32_t hi = 0;
      units_scratch.clear();
      for (std::uint32_t j = first; j < end; ++j) {
        const lnet::Synapse& syn = c.synapses[j];
        const std::int32_t input = loihi::SynapticInput(syn.weight(), f.weight_exp());
        const std::int32_t units = input / (std::int32_t{1} << kQUnitShift);
        if (units * (std::int32_t{1} << kQUnitShift) != input ||
            units < std::numeric_limits<std::int16_t>::min() ||
            units > std::numeric_limits<std::int16_t>::max()) {
          return InternalError(Cat("core ", c.id, " input axon ", a, ": synaptic input ", input,
                                   " is not a 16-bit multiple of 2^", kQUnitShift));
        }
        units_scratch.push_back(static_cast<std::int16_t>(units));
        lo = std::min<std::uint32_t>(lo, syn.compartment());
        hi = std::max<std::uint32_t>(hi, syn.compartment());
      }
      // Dense rows cost one vector add per 16 targets and are summed as
      // blocks; sparse scatters cost a dependent scalar add each. So a list
      // becomes a dense row over its target slice (shared by all lists into
      // that slice, which makes them one group) unless that row would be
      // much longer than the list. Duplicate targets stay sparse (their sum
      // might not fit int16).
      bool as_row = end > first;
      std::uint32_t row_lo = lo;
      std::uint32_t row_end = hi + 1;
      if (as_row) {
        for (const auto& sl : c.slices) {
          if (lo >= sl->first_compartment && hi < sl->first_compartment + sl->count) {
            row_lo = sl->first_compartment;
            row_end = sl->first_compartment + sl->count;
            break;
          }
        }
        if (row_end - row_lo > kMaxRowWidthPerSynapse * (end - first)) {
          row_lo = lo;
          row_end = hi + 1;
          if (row_end - row_lo > kMaxRowWidthPerSynapse * (end - first)) as_row = false;
        }
      }
      if (as_row) {
        const std::uint32_t padded = (row_end - row_lo + kRowPad - 1) / kRowPad * kRowPad;
        const std::uint32_t base = slice.comp_begin + row_lo;
        const auto [it, added] = group_index.try_emplace(
            std::make_pair(base, padded), static_cast<std::uint32_t>(e.groups.size()));
        if (added) e.groups.push_back({base, padded, static_cast<std::uint32_t>(k)});
        const auto row = static_cast<std::uint32_t>(e.dense_weight.size());
        e.dense_weight.resize(std::size_t{row} + padded, 0);
        std::vector<bool>& seen = seen_scratch;
        seen.assign(padded, false);
        for (std::uint32_t j = first; j < end && as_row; ++j) {
          const std::uint32_t col = c.synapses[j].compartment() - row_lo;
          if (seen[col]) as_row = false;
          seen[col] = true;
          e.dense_weight[row + col] = units_scratch[j - first];
        }
        if (as_row) {
          e.axon_group.push_back(it->second);
          e.dense_row.push_back(row);
        } else {
          e.dense_weight.resize(row);
          if (added) {
            e.groups.pop_back();
            group_index.erase(it);
          }
        }
      }
      if (!as_row) {
        e.axon_group.push_back(kNoGroup);
        e.dense_row.push_back(0);
        for (std::uint32_t j = first; j < end; ++j) {
          e.weight.push_back(units_scratch[j - first]);
          e.target.push_back(slice.comp_begin + c.synapses[j].compartment());
        }
      }
      e.syn_offset.push_back(static_cast<std::uint32_t>(e.weight.size()));
    }

    for (const auto& sl : c.slices) {
      if (sl->role != lnet::SliceRole::Neuron) continue;
      for (std::uint32_t i = 0; i < sl->count; ++i) {
        e.emit[slice.comp_begin + sl->first_compartment + i].layer_slot = sl->layer;
      }
    }
  }

  // Input ports, grouped by network input.
  e.input_offset.assign(std::size_t{e.num_inputs} + 1, 0);
  for (const auto& port : program.input_ports) e.input_offset[port->input + 1] += 1;
  for (std::uint32_t i = 0; i < e.num_inputs; ++i) e.input_offset[i + 1] += e.input_offset[i];
  e.input_axon.assign(program.input_ports.size(), 0);
  {
    std::vector<std::uint32_t> fill(e.input_offset.begin(), e.input_offset.end() - 1);
    for (const auto& port : program.input_ports) {
      const CoreSlice* dst = e.FindCore(port->core);
      assert(dst != nullptr);
      e.input_axon[fill[port->input]++] = dst->axon_begin + port->axon;
    }
  }
  e.output_compartment.assign(e.num_outputs, 0);
  for (const auto& port : program.output_ports) {
    const CoreSlice* src = e.FindCore(port->core);
    assert(src != nullptr);
    e.output_compartment[port->output] = src->comp_begin + port->compartment;
  }

  // Each compartment spikes at most once a step, so the messages of one step
  // are at most all output axons plus the host's queue.
  e.host.assign(host_cap, 0);
  e.pending.assign(total_out + host_cap, 0);
  e.rows.assign(total_out + host_cap, 0);
  e.spikes.assign(total_comp, 0);
  e.output_counts.assign(e.num_outputs, 0);
  e.last_output.assign(e.num_outputs, 0);
  e.layer_counts.assign(std::size_t{e.num_layers} + 1, 0);
  e.counters.resize(e.cores.size());
  e.quiet.assign(e.cores.size(), 0);
  e.touched.assign(e.cores.size(), 0);
  e.group_count.assign(e.groups.size(), 0);
  // Each compartment's emitted messages, merging its rows per group where
  // the sum fits int16.
  e.vm_offset.assign(total_comp + 1, 0);
  e.vms.reserve(total_out);
  for (std::uint32_t c = 0; c < total_comp; ++c) {
    const std::size_t own = e.vms.size();
    const EmitInfo& info = e.emit[c];
    for (std::uint32_t j = info.out_begin; j < info.out_begin + info.out_count; ++j) {
      const std::uint32_t a = e.out_target[j];
      const std::uint32_t g = e.axon_group[a];
      EmittedMessage* merged = nullptr;
      if (g != kNoGroup) {
        for (std::size_t i = own; i < e.vms.size(); ++i) {
          if (e.vms[i].group == g) merged = &e.vms[i];
        }
      }
      if (merged != nullptr) {
        const std::uint32_t len = e.groups[g].len;
        bool fits = true;
        for (std::uint32_t i = 0; i < len && fits; ++i) {
          const std::int32_t sum =
              std::int32_t{e.dense_weight[merged->row + i]} + e.dense_weight[e.dense_row[a] + i];
          fits = sum >= std::numeric_limits<std::int16_t>::min() &&
                 sum <= std::numeric_limits<std::int16_t>::max();
        }
        if (fits) {
          const auto row = static_cast<std::uint32_t>(e.dense_weight.size());
          e.dense_weight.resize(std::size_t{row} + len);
          for (std::uint32_t i = 0; i < len; ++i) {
            e.dense_weight[row + i] = static_cast<std::int16_t>(e.dense_weight[merged->row + i] +
                                                                e.dense_weight[e.dense_row[a] + i]);
          }
          merged->row = row;
          merged->ops += e.axon_ops[a];
          merged->sparse_ops += e.axon_sparse_ops[a];
          merged->messages += 1;
          continue;
        }
      }
      e.vms.push_back(
          {g, e.dense_row[a], e.axon_ops[a], 1, a, e.axon_core[a], e.axon_sparse_ops[a]});
    }
    e.vm_offset[c + 1] = static_cast<std::uint32_t>(e.vms.size());
  }
  // Bucket sizes: the emitted messages into each group.
  e.bucket_begin.assign(e.groups.size() + 1, 0);
  for (const EmittedMessage& vm : e.vms) {
    if (vm.group != kNoGroup) e.bucket_begin[vm.group + 1] += 1;
  }
  for (std::size_t g = 0; g < e.groups.size(); ++g) e.bucket_begin[g + 1] += e.bucket_begin[g];
  e.bucket.assign(e.bucket_begin.back(), 0);
  e.active_groups.assign(e.groups.size(), 0);
  for (std::size_t k = 0; k < e.cores.size(); ++k) e.counters[k].core_id = e.cores[k].id;

  return Engine(std::move(impl));
}

// ------------------------------------------------------------ the rest

Engine::Engine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;
Engine::~Engine() = default;

Status Engine::SendInput(std::uint32_t input_index) {
  Impl& e = *impl_;
  if (input_index >= e.num_inputs) {
    return InvalidArgumentError(
        Cat("SendInput: input ", input_index, " >= num_inputs (", e.num_inputs, ")"));
  }
  const std::uint32_t first = e.input_offset[input_index];
  const std::uint32_t n = e.input_offset[input_index + 1] - first;
  if (e.host_size + n > e.host.size()) return e.HostFull(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t a = e.input_axon[first + i];
    e.host[e.host_size++] = a;
    e.counters[e.axon_core[a]][Counter::kHostSpikesIn] += 1;
  }
  return OkStatus();
}

Status Engine::SendHostSpike(std::uint32_t core_id, std::uint32_t axon) {
  return impl_->QueueHost(core_id, axon, "SendHostSpike");
}

Status Engine::SendToAxon(std::uint32_t chip, std::uint32_t core_id, std::uint32_t axon) {
  const CoreSlice* core = impl_->FindCore(core_id);
  if (core != nullptr && static_cast<int>(chip) != core->location.chip) {
    return InvalidArgumentError(
        Cat("SendToAxon: chip ", chip, " but core ", core_id, " is on chip ", core->location.chip));
  }
  return impl_->QueueHost(core_id, axon, "SendToAxon");
}

void Engine::Step() { impl_->Step(); }
std::uint32_t Engine::current_step() const { return impl_->step; }

std::span<const std::uint64_t> Engine::output_spike_counts() const { return impl_->output_counts; }
std::span<const std::uint8_t> Engine::last_step_output_spikes() const { return impl_->last_output; }
void Engine::ClearOutputCounts() {
  std::fill(impl_->output_counts.begin(), impl_->output_counts.end(), 0);
}

std::span<const std::uint64_t> Engine::layer_spike_counts() const {
  return std::span<const std::uint64_t>(impl_->layer_counts).first(impl_->num_layers);
}
void Engine::ClearLayerCounts() {
  std::fill(impl_->layer_counts.begin(), impl_->layer_counts.end(), 0);
}

std::span<const std::uint32_t> Engine::last_step_spikes() const {
  return std::span<const std::uint32_t>(impl_->spikes).first(impl_->spikes_size);
}

CompartmentAddress Engine::Address(std::uint32_t global_compartment) const {
  const auto& cores = impl_->cores;
  assert(global_compartment < num_compartments());
  // The last core whose range starts at or before the index (empty cores
  // share a start with the next one, hence the loop over ties).
  auto it = std::upper_bound(cores.begin(), cores.end(), global_compartment,
                             [](std::uint32_t g, const CoreSlice& c) { return g < c.comp_begin; });
  while (it != cores.begin()) {
    --it;
    if (global_compartment < it->comp_end) return {it->id, global_compartment - it->comp_begin};
  }
  return {};
}

Status Engine::ResetCompartments(std::uint32_t core_id, std::uint32_t first, std::uint32_t count) {
  Impl& e = *impl_;
  const CoreSlice* core = e.FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("ResetCompartments: core ", core_id, " does not exist"));
  }
  const std::uint32_t n = core->comp_end - core->comp_begin;
  if (std::uint64_t{first} + count > n) {
    return InvalidArgumentError(Cat("ResetCompartments: compartments ", first, "+", count,
                                    " not within core ", core_id, "'s ", n, " compartments"));
  }
  const std::uint32_t b = core->comp_begin + first;
  std::fill_n(e.u.begin() + b, count, 0);
  std::fill_n(e.v.begin() + b, count, 0);
  std::fill_n(e.refractory.begin() + b, count, 0);
  e.counters[static_cast<std::size_t>(core - e.cores.data())][Counter::kCompartmentsReset] += count;
  return OkStatus();
}

void Engine::ResetState() {
  Impl& e = *impl_;
  std::fill(e.u.begin(), e.u.end(), 0);
  std::fill(e.v.begin(), e.v.end(), 0);
  std::fill(e.refractory.begin(), e.refractory.end(), 0);
  std::fill(e.q.begin(), e.q.end(), 0);
  std::fill(e.last_spike_step.begin(), e.last_spike_step.end(), 0);
  std::fill(e.last_output.begin(), e.last_output.end(), 0);
  e.pending_size = 0;
  e.pending_emitted = 0;
  e.host_size = 0;
  e.spikes_size = 0;
  e.step = 0;
  std::fill(e.quiet.begin(), e.quiet.end(), 0);
  std::fill(e.touched.begin(), e.touched.end(), 0);
  ClearOutputCounts();
  ClearLayerCounts();
  ResetCounters();
}

StatusOr<loihi::CompartmentState> Engine::compartment_state(std::uint32_t core_id,
                                                            std::uint32_t compartment) const {
  const CoreSlice* core = impl_->FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("compartment_state: core ", core_id, " does not exist"));
  }
  if (compartment >= core->comp_end - core->comp_begin) {
    return InvalidArgumentError(Cat("compartment_state: compartment ", compartment, " >= core ",
                                    core_id, "'s ", core->comp_end - core->comp_begin,
                                    " compartments"));
  }
  const std::uint32_t g = core->comp_begin + compartment;
  return loihi::CompartmentState{impl_->u[g], impl_->v[g], impl_->refractory[g]};
}

std::span<const CoreCounters> Engine::counters() const { return impl_->counters; }
void Engine::ResetCounters() {
  for (CoreCounters& c : impl_->counters) c.value.fill(0);
}

std::uint32_t Engine::num_cores() const { return static_cast<std::uint32_t>(impl_->cores.size()); }
std::uint32_t Engine::num_compartments() const {
  return static_cast<std::uint32_t>(impl_->u.size());
}
std::uint32_t Engine::num_inputs() const { return impl_->num_inputs; }
std::uint32_t Engine::num_outputs() const { return impl_->num_outputs; }
std::uint32_t Engine::num_layers() const { return impl_->num_layers; }
std::uint32_t Engine::tiles_in_use() const { return impl_->tiles_in_use; }

std::size_t Engine::memory_bytes() const {
  const Impl& e = *impl_;
  auto b = [](const auto& vec) { return vec.capacity() * sizeof(vec[0]); };
  return sizeof(Impl) + b(e.cores) + b(e.id_to_index) + b(e.u) + b(e.v) + b(e.refractory) + b(e.q) +
         b(e.spiked) + b(e.runs) + b(e.emit) + b(e.last_spike_step) + b(e.profiles) +
         b(e.out_target) + b(e.syn_offset) + b(e.axon_group) + b(e.dense_row) + b(e.axon_ops) +
         b(e.axon_sparse_ops) + b(e.axon_core) + b(e.weight) + b(e.target) + b(e.dense_weight) +
         b(e.groups) + b(e.group_count) + b(e.bucket_begin) + b(e.vm_offset) + b(e.vms) +
         b(e.bucket) + b(e.active_groups) + b(e.input_offset) + b(e.input_axon) +
         b(e.output_compartment) + b(e.pending) + b(e.rows) + b(e.host) + b(e.spikes) +
         b(e.output_counts) + b(e.last_output) + b(e.layer_counts) + b(e.counters) + b(e.quiet) +
         b(e.touched);
}

}  // namespace sddpg::runtime
