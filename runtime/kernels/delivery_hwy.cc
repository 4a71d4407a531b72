// The delivery kernels (block_add.h, batch_add.h) written once with Highway
// and compiled by foreach_target.h for every SIMD target the architecture
// has (kernels/simd_targets.h lists them); the HWY_ONCE part at the end
// builds the table the selectors pick from at run time.
//
// Compiled in: all attainable targets (HWY_COMPILE_ALL_ATTAINABLE, so the
// scalar fallback is there for SimdPath::kPortable even where the baseline
// has SIMD), minus SSSE3 (any x86-64 CPU since 2008 has SSE4). x86-64:
// AVX3 (AVX-512 F/BW/DQ/VL), AVX2, SSE4, SCALAR. aarch64: SVE2_128,
// SVE_256, SVE2, SVE, NEON, SCALAR. (GCC 12.2 trips Highway's EMU128 bug
// check, so the fallback is HWY_SCALAR, one lane per vector.)
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS HWY_SSSE3
#endif

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels/delivery_hwy.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep
// foreach_target.h re-includes this file once per target, then once more
// with the static target; everything below up to HWY_ONCE is per target.
#include <cstring>

#include "hwy/highway.h"
#include "kernels/batch_add.h"
#include "kernels/block_add.h"
#include "kernels/simd_targets.h"

HWY_BEFORE_NAMESPACE();
namespace sddpg::runtime::kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// AVX-512 has mask registers: a lane mask loaded as bits (kmov) and a
// masked add beat an AND with a mask vector loaded per chunk. Elsewhere
// (AVX2, SSE4, NEON, SVE, scalar) the masks stay vectors of 0 / ~0.
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3
constexpr bool kMaskBits = true;
#else
constexpr bool kMaskBits = false;
#endif
// Vector registers of the target: sizes the register tiles below.
#if HWY_ARCH_X86 && HWY_TARGET > HWY_AVX3
constexpr int kRegisters = 16;
#else
constexpr int kRegisters = 32;
#endif

// ---------------------------------------------------------------- BlockAdd

// Four vectors of q stay in registers over all rows, then one vector, then
// the scalar tail. The weights are widened int16 -> int32 on load; the sums
// are kept unsigned (modulo 2^32).
void BlockAdd(const std::int16_t* HWY_RESTRICT w, const std::uint32_t* rows, std::size_t count,
              std::uint32_t len, std::uint32_t* HWY_RESTRICT qq) {
  const hn::ScalableTag<std::uint32_t> du;
  const hn::Rebind<std::int32_t, decltype(du)> di;
  const hn::Rebind<std::int16_t, decltype(du)> d16;
  const std::size_t n = hn::Lanes(du);
  auto widen = [&](const std::int16_t* p)
                   HWY_ATTR { return hn::BitCast(du, hn::PromoteTo(di, hn::LoadU(d16, p))); };
  std::size_t j = 0;
  for (; j + 4 * n <= len; j += 4 * n) {
    auto a0 = hn::LoadU(du, qq + j);
    auto a1 = hn::LoadU(du, qq + j + n);
    auto a2 = hn::LoadU(du, qq + j + 2 * n);
    auto a3 = hn::LoadU(du, qq + j + 3 * n);
    for (std::size_t r = 0; r < count; ++r) {
      const std::int16_t* row = w + rows[r] + j;
      a0 = hn::Add(a0, widen(row));
      a1 = hn::Add(a1, widen(row + n));
      a2 = hn::Add(a2, widen(row + 2 * n));
      a3 = hn::Add(a3, widen(row + 3 * n));
    }
    hn::StoreU(a0, du, qq + j);
    hn::StoreU(a1, du, qq + j + n);
    hn::StoreU(a2, du, qq + j + 2 * n);
    hn::StoreU(a3, du, qq + j + 3 * n);
  }
  for (; j + n <= len; j += n) {
    auto a = hn::LoadU(du, qq + j);
    for (std::size_t r = 0; r < count; ++r) a = hn::Add(a, widen(w + rows[r] + j));
    hn::StoreU(a, du, qq + j);
  }
  for (; j < len; ++j) {
    std::uint32_t acc = qq[j];
    for (std::size_t r = 0; r < count; ++r) acc += static_cast<std::uint32_t>(w[rows[r] + j]);
    qq[j] = acc;
  }
}

// The same block summed in 16-bit lanes (block_add.h, SelectBlockAdd16):
// four vectors of int16 partial sums per column chunk stay in registers
// over all rows (twice the columns per add of BlockAdd, no widening per
// row), then each column's sum, sign-extended, is added to q once. Every
// column, the scalar tail's too, gets q += sext16(sum mod 2^16), so q is the
// same on every target, not only modulo 2^16.
//
// BlockAdd8 (SelectBlockAdd8) takes the same path from rows of int8
// mantissas, row value = mantissa << shift: each mantissa is sign-extended
// to 16 bits on load and each column's sum shifted once before it joins q.
// Shifting left multiplies by 2^shift, which distributes over addition
// modulo 2^16, so the sums equal BlockAdd16's of the int16 values: half the
// bytes read for the same adds.
//
// Full-width vectors on every target (512-bit on AVX-512: 128 columns a
// chunk). They need the rows on cache lines: the planner starts every row
// at a multiple of kRowPad = 32 entries of a 64-byte aligned table
// (engine_state.h); at 32-byte offsets from a 16-byte aligned vector, half
// the 512-bit loads split a line and 256-bit vectors were faster.
using Block16Tag = hn::ScalableTag<std::uint16_t>;

// W: std::int16_t (the values) or std::int8_t (mantissas, kShifted).
template <typename W>
HWY_INLINE void BlockSum16(const W* HWY_RESTRICT w, const std::uint32_t* rows, std::size_t count,
                           std::uint32_t len, int shift, std::uint32_t* HWY_RESTRICT qq) {
  constexpr bool kShifted = sizeof(W) == 1;
  const Block16Tag d16;
  const hn::Rebind<std::int16_t, decltype(d16)> di16;
  const hn::Rebind<W, decltype(d16)> dw;
  const hn::ScalableTag<std::uint32_t> du;
  const hn::Rebind<std::int32_t, decltype(du)> di;
  const hn::Rebind<std::int16_t, decltype(du)> dh;
  const std::size_t n = hn::Lanes(d16);
  const std::size_t n32 = hn::Lanes(du);  // divides n (n / 2, or n on AVX-512)
  HWY_ALIGN std::int16_t sums[4 * hn::MaxLanes(d16)];
  std::uint16_t* sums16 = reinterpret_cast<std::uint16_t*>(sums);
  // n weights from p as 16-bit lanes (int8: sign-extended).
  auto load = [&](const W* p) HWY_ATTR {
    if constexpr (kShifted) {
      return hn::BitCast(d16, hn::PromoteTo(di16, hn::LoadU(dw, p)));
    } else {
      return hn::BitCast(d16, hn::LoadU(dw, p));
    }
  };
  // Stores a chunk's sums, shifted for mantissas.
  auto store = [&](hn::Vec<Block16Tag> sum, std::uint16_t* to) HWY_ATTR {
    if constexpr (kShifted) sum = hn::ShiftLeftSame(sum, shift);
    hn::Store(sum, d16, to);
  };
  // q[j, j + columns) += the sign-extended sums.
  auto add_sums = [&](std::size_t j, std::size_t columns) HWY_ATTR {
    for (std::size_t k = 0; k < columns; k += n32) {
      const auto wide = hn::BitCast(du, hn::PromoteTo(di, hn::LoadU(dh, sums + k)));
      hn::StoreU(hn::Add(hn::LoadU(du, qq + j + k), wide), du, qq + j + k);
    }
  };
  std::size_t j = 0;
  for (; j + 4 * n <= len; j += 4 * n) {
    auto a0 = hn::Zero(d16);
    auto a1 = hn::Zero(d16);
    auto a2 = hn::Zero(d16);
    auto a3 = hn::Zero(d16);
    for (std::size_t r = 0; r < count; ++r) {
      const W* row = w + rows[r] + j;
      a0 = hn::Add(a0, load(row));
      a1 = hn::Add(a1, load(row + n));
      a2 = hn::Add(a2, load(row + 2 * n));
      a3 = hn::Add(a3, load(row + 3 * n));
    }
    store(a0, sums16);
    store(a1, sums16 + n);
    store(a2, sums16 + 2 * n);
    store(a3, sums16 + 3 * n);
    add_sums(j, 4 * n);
  }
  for (; j + n <= len; j += n) {
    auto a = hn::Zero(d16);
    for (std::size_t r = 0; r < count; ++r) a = hn::Add(a, load(w + rows[r] + j));
    store(a, sums16);
    add_sums(j, n);
  }
  for (; j < len; ++j) {
    std::uint16_t sum = 0;
    for (std::size_t r = 0; r < count; ++r)
      sum = static_cast<std::uint16_t>(sum + static_cast<std::uint16_t>(w[rows[r] + j]));
    if constexpr (kShifted) sum = static_cast<std::uint16_t>(sum << shift);
    qq[j] += static_cast<std::uint32_t>(std::int32_t{static_cast<std::int16_t>(sum)});
  }
}

void BlockAdd16(const std::int16_t* HWY_RESTRICT w, const std::uint32_t* rows, std::size_t count,
                std::uint32_t len, std::uint32_t* HWY_RESTRICT qq) {
  BlockSum16(w, rows, count, len, 0, qq);
}

void BlockAdd8(const std::int8_t* HWY_RESTRICT w, const std::uint32_t* rows, std::size_t count,
               std::uint32_t len, int shift, std::uint32_t* HWY_RESTRICT qq) {
  BlockSum16(w, rows, count, len, shift, qq);
}

// ------------------------------------------------------- batched kernels

// Vectors of at most kBatchLaneQuantum lanes: Highway's lane counts are
// powers of two (SVE too), so one divides the quantum and a lane loop over
// a multiple of it never has a tail, whatever the vector length.
template <typename T>
using LaneTag = hn::CappedTag<T, kBatchLaneQuantum>;

// Where row r's lane masks are, in the form the target adds under: bits
// (kMaskBits: one per lane, lanes / 8 bytes a row) or lane vectors of 0 / ~0
// (lanes elements a row).
template <typename T>
struct RowMasks {
  const std::uint8_t* bits;
  const T* vectors;
  std::size_t stride;

  template <class D>
  HWY_INLINE auto Get(D d, std::size_t r, std::size_t lane) const {
    if constexpr (kMaskBits) {
      return hn::LoadMaskBits(d, bits + r * stride + lane / 8);
    } else {
      return hn::LoadU(d, vectors + r * stride + lane);
    }
  }
};

template <class D, class M>
HWY_INLINE hn::Vec<D> MaskedAdd(hn::Vec<D> acc, hn::Vec<D> x, M m) {
  if constexpr (kMaskBits) {
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3
    // The merge-masked add itself: GCC turns IfThenElse(m, acc + x, acc)
    // into a copy of acc and an add into the copy once the register tile
    // is large (24 accumulators).
    using T = hn::TFromD<D>;
    if constexpr (sizeof(T) == 2 && hn::MaxLanes(D()) == 32) {
      __m512i a = acc.raw;
      asm("vpaddw %[x], %[a], %[a]%{%[k]%}" : [a] "+v"(a) : [x] "v"(x.raw), [k] "Yk"(m.raw));
      return hn::Vec<D>{a};
    } else if constexpr (sizeof(T) == 4 && hn::MaxLanes(D()) == 16) {
      return hn::Vec<D>{_mm512_mask_add_epi32(acc.raw, m.raw, acc.raw, x.raw)};
    }
#endif
    return hn::IfThenElse(m, hn::Add(acc, x), acc);
  } else {
    return hn::Add(acc, hn::And(x, m));
  }
}

// The rows' byte masks (0 / 0xFF per lane) in the form RowMasks<T> reads:
// bits (kMaskBits) or 0 / ~0 lane vectors of T, made once per call.
template <typename T>
HWY_INLINE RowMasks<T> MakeRowMasks(const std::uint32_t* mask_offset, const std::uint8_t* masks,
                                    std::size_t count, std::size_t lanes, std::uint32_t* scratch) {
  const LaneTag<T> d;
  const hn::RebindToSigned<decltype(d)> di;
  const hn::Rebind<std::int8_t, decltype(di)> d8;
  const std::size_t n = hn::Lanes(d);
  // 0 / 0xFF bytes as int8 are 0 / -1, which sign-extend to 0 / ~0.
  auto widened = [&](const std::uint8_t* m) HWY_ATTR {
    return hn::PromoteTo(di, hn::LoadU(d8, reinterpret_cast<const std::int8_t*>(m)));
  };
  if constexpr (kMaskBits) {
    static_assert(!kMaskBits || hn::MaxLanes(LaneTag<T>()) % 8 == 0,
                  "mask bits pack whole bytes only");
    std::uint8_t* bits = reinterpret_cast<std::uint8_t*>(scratch);
    for (std::size_t r = 0; r < count; ++r) {
      const std::uint8_t* m = masks + mask_offset[r];
      for (std::size_t b = 0; b < lanes; b += n) {
        hn::StoreMaskBits(di, hn::MaskFromVec(widened(m + b)), bits + r * (lanes / 8) + b / 8);
      }
    }
    return {bits, nullptr, lanes / 8};
  } else {
    T* vectors = reinterpret_cast<T*>(scratch);
    for (std::size_t r = 0; r < count; ++r) {
      const std::uint8_t* m = masks + mask_offset[r];
      for (std::size_t b = 0; b < lanes; b += n) {
        hn::StoreU(hn::BitCast(d, widened(m + b)), d, vectors + r * lanes + b);
      }
    }
    return {nullptr, vectors, lanes};
  }
}

// The register tile: accumulators for targets j .. j + Targets - 1 by lanes
// b .. b + Chunks * Lanes(d) - 1 stay in registers while all rows stream
// past, each row's weight broadcast once per target. SVE vectors are
// sizeless (no arrays of them), hence the named grid a<t><c>: the
// `if constexpr` keeps the Targets x Chunks corner, the compiler drops the
// rest.
// One target a line, by hand: clang-format reflows this list differently on
// each pass.
// clang-format off
#define SDDPG_TILE_GRID(X)               \
  X(0, 0) X(0, 1) X(0, 2) X(0, 3)        \
  X(1, 0) X(1, 1) X(1, 2) X(1, 3)        \
  X(2, 0) X(2, 1) X(2, 2) X(2, 3)        \
  X(3, 0) X(3, 1) X(3, 2) X(3, 3)        \
  X(4, 0) X(4, 1) X(4, 2) X(4, 3)        \
  X(5, 0) X(5, 1) X(5, 2) X(5, 3)        \
  X(6, 0) X(6, 1) X(6, 2) X(6, 3)        \
  X(7, 0) X(7, 1) X(7, 2) X(7, 3)
// clang-format on
#define SDDPG_TILE_TARGETS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)
#define SDDPG_TILE_CHUNKS(X) X(0) X(1) X(2) X(3)

template <int Chunks, int Targets, typename T, typename W>
HWY_INLINE void Tile(const W* HWY_RESTRICT w, const std::uint32_t* rows, const RowMasks<T>& masks,
                     std::size_t count, std::size_t j, std::size_t lanes, std::size_t b,
                     T* HWY_RESTRICT qq) {
  static_assert(Chunks >= 1 && Chunks <= 4 && Targets >= 1 && Targets <= 8);
  const LaneTag<T> d;
  const std::size_t n = hn::Lanes(d);
  T* q = qq + j * lanes + b;
#define SDDPG_LOAD(t, c)      \
  auto a##t##c = hn::Zero(d); \
  if constexpr (t < Targets && c < Chunks) a##t##c = hn::LoadU(d, q + t * lanes + c * n);
  SDDPG_TILE_GRID(SDDPG_LOAD)
#undef SDDPG_LOAD
  for (std::size_t r = 0; r < count; ++r) {
#define SDDPG_MASK(c) const auto m##c = masks.Get(d, r, b + (c < Chunks ? c : 0) * n);
    SDDPG_TILE_CHUNKS(SDDPG_MASK)
#undef SDDPG_MASK
    const W* row = w + rows[r] + j;
#define SDDPG_WEIGHT(t) const auto x##t = hn::Set(d, static_cast<T>(row[t < Targets ? t : 0]));
    SDDPG_TILE_TARGETS(SDDPG_WEIGHT)
#undef SDDPG_WEIGHT
#define SDDPG_ADD(t, c) \
  if constexpr (t < Targets && c < Chunks) a##t##c = MaskedAdd<LaneTag<T>>(a##t##c, x##t, m##c);
    SDDPG_TILE_GRID(SDDPG_ADD)
#undef SDDPG_ADD
  }
#define SDDPG_STORE(t, c) \
  if constexpr (t < Targets && c < Chunks) hn::StoreU(a##t##c, d, q + t * lanes + c * n);
  SDDPG_TILE_GRID(SDDPG_STORE)
#undef SDDPG_STORE
}

// Lanes b .. b + Chunks * Lanes(d) - 1 of every target: Targets at a time,
// then one by one.
template <int Chunks, int Targets, typename T, typename W>
HWY_INLINE void TargetsThenTail(const W* HWY_RESTRICT w, const std::uint32_t* rows,
                                const RowMasks<T>& masks, std::size_t count, std::size_t len,
                                std::size_t lanes, std::size_t b, T* HWY_RESTRICT qq) {
  std::size_t j = 0;
  for (; j + Targets <= len; j += Targets) {
    Tile<Chunks, Targets>(w, rows, masks, count, j, lanes, b, qq);
  }
  for (; j < len; ++j) Tile<Chunks, 1>(w, rows, masks, count, j, lanes, b, qq);
}

// Every lane, in tiles as wide as the registers allow (Chunks vectors of
// lanes by Targets targets), then narrower ones for the remaining lanes.
template <int Targets, typename T, typename W>
HWY_INLINE void AllLanes(const W* HWY_RESTRICT w, const std::uint32_t* rows,
                         const RowMasks<T>& masks, std::size_t count, std::size_t len,
                         std::size_t lanes, T* HWY_RESTRICT qq) {
  const std::size_t n = hn::Lanes(LaneTag<T>());
  std::size_t b = 0;
  if constexpr (kRegisters >= 32) {
    for (; b + 4 * n <= lanes; b += 4 * n) {
      TargetsThenTail<4, Targets>(w, rows, masks, count, len, lanes, b, qq);
    }
  }
  for (; b + 2 * n <= lanes; b += 2 * n) {
    TargetsThenTail<2, Targets>(w, rows, masks, count, len, lanes, b, qq);
  }
  for (; b < lanes; b += n) TargetsThenTail<1, Targets>(w, rows, masks, count, len, lanes, b, qq);
}

void BatchAdd(const std::int32_t* HWY_RESTRICT w, const std::uint32_t* rows,
              const std::uint32_t* mask_offset, const std::uint8_t* masks, std::uint32_t* scratch,
              std::size_t count, std::uint32_t len, std::uint32_t lanes,
              std::uint32_t* HWY_RESTRICT qq) {
  const RowMasks<std::uint32_t> row_masks =
      MakeRowMasks<std::uint32_t>(mask_offset, masks, count, lanes, scratch);
  // 4 targets x (4 or 2) vectors of accumulators.
  AllLanes<4>(w, rows, row_masks, count, len, lanes, qq);
}

// ------------------------------------------ 16-bit: pairs of targets

// A 16-bit weight has no broadcast from memory that is a plain load on
// x86 (words go through the shuffle unit; a 32-bit broadcast is a load), so
// with AVX-512 the 16-bit kernel keeps two targets per vector: lo / hi =
// InterleaveLower / InterleaveUpper(target t's lanes, target t + 1's lanes),
// and one 32-bit broadcast of the adjacent weights (w[t], w[t + 1]) serves
// both targets and every vector of lanes. The row masks are interleaved the
// same way once per call (as bits: 2 x lanes / 8 bytes a row). Written with
// Highway's per-128-bit-block interleaves (which x86 and NEON have; SVE's
// are whole-vector), but compiled for AVX-512 only, where it pays: with
// AVX2's 16 registers and mask vectors from memory the SAN benchmark ran at
// 38 k inferences/s against 58 k with one target per vector (same run,
// loaded machine), and Arm's LD1R broadcasts 16 bits as a plain load.
// Elsewhere one target per vector (Tile above).
#undef SDDPG_TARGET_PAIRS
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3
#define SDDPG_TARGET_PAIRS 1
#else
#define SDDPG_TARGET_PAIRS 0
#endif

#if SDDPG_TARGET_PAIRS
using PairTag = LaneTag<std::uint16_t>;

// Row r's interleaved masks of lane chunk k (lanes k * n .. k * n + n - 1,
// n = Lanes(PairTag)): lo then hi, as bits (kMaskBits, n / 8 bytes each)
// or vectors of 0 / ~0 (n values each).
struct PairMasks {
  const std::uint8_t* bits;
  const std::uint16_t* vectors;
  std::size_t stride;  // per row, in bytes (bits) or values (vectors)

  HWY_INLINE auto Lo(PairTag d, std::size_t r, std::size_t k) const {
    const std::size_t n = hn::Lanes(d);
    if constexpr (kMaskBits) {
      return hn::LoadMaskBits(d, bits + r * stride + k * (n / 4));
    } else {
      return hn::LoadU(d, vectors + r * stride + k * 2 * n);
    }
  }
  HWY_INLINE auto Hi(PairTag d, std::size_t r, std::size_t k) const {
    const std::size_t n = hn::Lanes(d);
    if constexpr (kMaskBits) {
      return hn::LoadMaskBits(d, bits + r * stride + k * (n / 4) + n / 8);
    } else {
      return hn::LoadU(d, vectors + r * stride + k * 2 * n + n);
    }
  }
};

// Every row's byte masks widened to 16-bit 0 / ~0 and interleaved with
// themselves, so mask element i of lo / hi belongs to the lane of
// accumulator element i.
HWY_INLINE PairMasks MakePairMasks(const std::uint32_t* mask_offset, const std::uint8_t* masks,
                                   std::size_t count, std::size_t lanes, std::uint32_t* scratch) {
  const PairTag d;
  const hn::RebindToSigned<PairTag> di;
  const hn::Rebind<std::int8_t, decltype(di)> d8;
  const std::size_t n = hn::Lanes(d);
  std::uint8_t* bytes = reinterpret_cast<std::uint8_t*>(scratch);
  std::uint16_t* vectors = reinterpret_cast<std::uint16_t*>(scratch);
  const std::size_t stride = kMaskBits ? lanes / 4 : 2 * lanes;
  for (std::size_t r = 0; r < count; ++r) {
    const std::int8_t* m = reinterpret_cast<const std::int8_t*>(masks + mask_offset[r]);
    for (std::size_t k = 0; k * n < lanes; ++k) {
      // 0 / 0xFF bytes as int8 are 0 / -1, which sign-extend to 0 / ~0.
      const auto m16 = hn::BitCast(d, hn::PromoteTo(di, hn::LoadU(d8, m + k * n)));
      const auto lo = hn::InterleaveLower(d, m16, m16);
      const auto hi = hn::InterleaveUpper(d, m16, m16);
      if constexpr (kMaskBits) {
        std::uint8_t* out = bytes + r * stride + k * (n / 4);
        hn::StoreMaskBits(d, hn::MaskFromVec(lo), out);
        hn::StoreMaskBits(d, hn::MaskFromVec(hi), out + n / 8);
      } else {
        std::uint16_t* out = vectors + r * stride + k * 2 * n;
        hn::StoreU(lo, d, out);
        hn::StoreU(hi, d, out + n);
      }
    }
  }
  return kMaskBits ? PairMasks{bytes, nullptr, stride} : PairMasks{nullptr, vectors, stride};
}

// The accumulators are a named grid (lo<p><c>, hi<p><c>) as Tile's: GCC
// keeps arrays of vectors in registers badly (copies and spills per add).
// clang-format off
#define SDDPG_PAIR_GRID(X)                                   \
  X(0, 0) X(0, 1) X(1, 0) X(1, 1) X(2, 0) X(2, 1)            \
  X(3, 0) X(3, 1) X(4, 0) X(4, 1) X(5, 0) X(5, 1)            \
  X(6, 0) X(6, 1) X(7, 0) X(7, 1) X(8, 0) X(8, 1)            \
  X(9, 0) X(9, 1) X(10, 0) X(10, 1) X(11, 0) X(11, 1)
#define SDDPG_PAIR_PAIRS(X) \
  X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11)
// clang-format on

template <int Chunks, int Pairs, bool kHalfLast>
HWY_INLINE void PairTile(const std::int16_t* HWY_RESTRICT w, const std::uint32_t* rows,
                         const PairMasks& masks, std::size_t count, std::size_t j,
                         std::size_t lanes, std::size_t k0, std::uint16_t* HWY_RESTRICT qq) {
  static_assert(Chunks >= 1 && Chunks <= 2 && Pairs >= 1 && Pairs <= 12);
  const PairTag d;
  const hn::Repartition<std::uint32_t, PairTag> d32;
  const std::size_t n = hn::Lanes(d);
  std::uint16_t* q = qq + j * lanes + k0 * n;
  // Pair p is absent's second target is absent (kHalfLast, last pair).
#define SDDPG_ABSENT(p) (kHalfLast && (p) == Pairs - 1)
#define SDDPG_LOAD(p, c)                                                                          \
  auto lo##p##c = hn::Zero(d);                                                                    \
  auto hi##p##c = hn::Zero(d);                                                                    \
  if constexpr (p < Pairs && c < Chunks) {                                                        \
    const auto a = hn::LoadU(d, q + 2 * p * lanes + c * n);                                       \
    const auto b = SDDPG_ABSENT(p) ? hn::Zero(d) : hn::LoadU(d, q + (2 * p + 1) * lanes + c * n); \
    lo##p##c = hn::InterleaveLower(d, a, b);                                                      \
    hi##p##c = hn::InterleaveUpper(d, a, b);                                                      \
  }
  SDDPG_PAIR_GRID(SDDPG_LOAD)
#undef SDDPG_LOAD
  for (std::size_t r = 0; r < count; ++r) {
    const std::int16_t* row = w + rows[r] + j;
    const auto mlo0 = masks.Lo(d, r, k0);
    const auto mhi0 = masks.Hi(d, r, k0);
    const auto mlo1 = masks.Lo(d, r, k0 + (Chunks > 1 ? 1 : 0));
    const auto mhi1 = masks.Hi(d, r, k0 + (Chunks > 1 ? 1 : 0));
    // w[t] in the low half, w[t + 1] in the high one.
#define SDDPG_WEIGHT(p)                                    \
  std::uint32_t pair##p = 0;                               \
  if constexpr (p < Pairs) {                               \
    if constexpr (SDDPG_ABSENT(p)) {                       \
      pair##p = static_cast<std::uint16_t>(row[2 * p]);    \
    } else {                                               \
      std::memcpy(&pair##p, row + 2 * p, sizeof(pair##p)); \
    }                                                      \
  }                                                        \
  const auto x##p = hn::BitCast(d, hn::Set(d32, pair##p));
    SDDPG_PAIR_PAIRS(SDDPG_WEIGHT)
#undef SDDPG_WEIGHT
#define SDDPG_ADD(p, c)                                    \
  if constexpr (p < Pairs && c < Chunks) {                 \
    lo##p##c = MaskedAdd<PairTag>(lo##p##c, x##p, mlo##c); \
    hi##p##c = MaskedAdd<PairTag>(hi##p##c, x##p, mhi##c); \
  }
    SDDPG_PAIR_GRID(SDDPG_ADD)
#undef SDDPG_ADD
  }
  // Per 128-bit block, three more rounds of the same interleave restore
  // the two targets' lane order (the block's 16 values come back after four
  // perfect shuffles).
#define SDDPG_STORE(p, c)                                                             \
  if constexpr (p < Pairs && c < Chunks) {                                            \
    const auto x1 = hn::InterleaveLower(d, lo##p##c, hi##p##c);                       \
    const auto y1 = hn::InterleaveUpper(d, lo##p##c, hi##p##c);                       \
    const auto x2 = hn::InterleaveLower(d, x1, y1);                                   \
    const auto y2 = hn::InterleaveUpper(d, x1, y1);                                   \
    hn::StoreU(hn::InterleaveLower(d, x2, y2), d, q + 2 * p * lanes + c * n);         \
    if constexpr (!SDDPG_ABSENT(p)) {                                                 \
      hn::StoreU(hn::InterleaveUpper(d, x2, y2), d, q + (2 * p + 1) * lanes + c * n); \
    }                                                                                 \
  }
  SDDPG_PAIR_GRID(SDDPG_STORE)
#undef SDDPG_STORE
#undef SDDPG_ABSENT
}
#undef SDDPG_PAIR_GRID
#undef SDDPG_PAIR_PAIRS

// Lane chunks k0 .. k0 + Chunks - 1 of every target: Pairs pairs at a time,
// then pair by pair, then an odd last target.
template <int Chunks, int Pairs>
HWY_INLINE void PairsThenTail(const std::int16_t* HWY_RESTRICT w, const std::uint32_t* rows,
                              const PairMasks& masks, std::size_t count, std::size_t len,
                              std::size_t lanes, std::size_t k0, std::uint16_t* HWY_RESTRICT qq) {
  std::size_t j = 0;
  for (; j + 2 * Pairs <= len; j += 2 * Pairs) {
    PairTile<Chunks, Pairs, false>(w, rows, masks, count, j, lanes, k0, qq);
  }
  for (; j + 2 <= len; j += 2) PairTile<Chunks, 1, false>(w, rows, masks, count, j, lanes, k0, qq);
  if (j < len) PairTile<Chunks, 1, true>(w, rows, masks, count, j, lanes, k0, qq);
}
#endif  // SDDPG_TARGET_PAIRS

void BatchAdd16(const std::int16_t* HWY_RESTRICT w, const std::uint32_t* rows,
                const std::uint32_t* mask_offset, const std::uint8_t* masks, std::uint32_t* scratch,
                std::size_t count, std::uint32_t len, std::uint32_t lanes,
                std::uint16_t* HWY_RESTRICT qq) {
#if SDDPG_TARGET_PAIRS
  const PairMasks pair_masks = MakePairMasks(mask_offset, masks, count, lanes, scratch);
  const std::size_t chunks = lanes / hn::Lanes(PairTag());
  // 24 accumulators (6 pairs x 2 chunks: each broadcast serves 4 adds).
  constexpr int kPairs = 6;
  std::size_t k = 0;
  for (; k + 2 <= chunks; k += 2) {
    PairsThenTail<2, kPairs>(w, rows, pair_masks, count, len, lanes, k, qq);
  }
  if (k < chunks) PairsThenTail<1, 2 * kPairs>(w, rows, pair_masks, count, len, lanes, k, qq);
#else
  const RowMasks<std::uint16_t> row_masks =
      MakeRowMasks<std::uint16_t>(mask_offset, masks, count, lanes, scratch);
  // With 32 registers (NEON, SVE) 6 targets x 4 vectors (each weight
  // broadcast serves 4 adds) where there are that many lanes, else 8 x 2;
  // with 16 (AVX2, SSE4, x86 scalar), 4 x 2.
  if constexpr (kRegisters >= 32) {
    const std::size_t n = hn::Lanes(LaneTag<std::uint16_t>());
    std::size_t b = 0;
    for (; b + 4 * n <= lanes; b += 4 * n) {
      TargetsThenTail<4, 6>(w, rows, row_masks, count, len, lanes, b, qq);
    }
    for (; b + 2 * n <= lanes; b += 2 * n) {
      TargetsThenTail<2, 8>(w, rows, row_masks, count, len, lanes, b, qq);
    }
    for (; b < lanes; b += n) TargetsThenTail<1, 8>(w, rows, row_masks, count, len, lanes, b, qq);
  } else {
    AllLanes<4>(w, rows, row_masks, count, len, lanes, qq);
  }
#endif
}

#undef SDDPG_TILE_GRID
#undef SDDPG_TILE_TARGETS
#undef SDDPG_TILE_CHUNKS

}  // namespace HWY_NAMESPACE
}  // namespace sddpg::runtime::kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace sddpg::runtime::kernels {
namespace {

// Every compiled target, best first (Highway: lower bit = better).
#define SDDPG_TARGET(NAME)                    \
  KernelTarget{HWY_##NAME,                    \
               HWY_CHOOSE_##NAME(BlockAdd),   \
               HWY_CHOOSE_##NAME(BlockAdd16), \
               HWY_CHOOSE_##NAME(BlockAdd8),  \
               HWY_CHOOSE_##NAME(BatchAdd),   \
               HWY_CHOOSE_##NAME(BatchAdd16)},
#if !(HWY_TARGETS & (HWY_SCALAR | HWY_EMU128))
#error "the portable fallback (HWY_SCALAR or HWY_EMU128) must be compiled for SimdPath::kPortable"
#endif
constexpr std::int64_t kFallbackTarget = (HWY_TARGETS & HWY_EMU128) ? HWY_EMU128 : HWY_SCALAR;

const KernelTarget kCompiled[] = {
#if HWY_ARCH_X86
    SDDPG_TARGET(AVX3_DL) SDDPG_TARGET(AVX3) SDDPG_TARGET(AVX2) SDDPG_TARGET(SSE4)
        SDDPG_TARGET(SSSE3)
#elif HWY_ARCH_ARM_A64
    SDDPG_TARGET(SVE2_128) SDDPG_TARGET(SVE_256) SDDPG_TARGET(SVE2) SDDPG_TARGET(SVE)
        SDDPG_TARGET(NEON)
#endif
            KernelTarget{kFallbackTarget, HWY_CHOOSE_FALLBACK(BlockAdd),
                         HWY_CHOOSE_FALLBACK(BlockAdd16), HWY_CHOOSE_FALLBACK(BlockAdd8),
                         HWY_CHOOSE_FALLBACK(BatchAdd), HWY_CHOOSE_FALLBACK(BatchAdd16)},
};
#undef SDDPG_TARGET

struct Available {
  KernelTarget targets[sizeof(kCompiled) / sizeof(kCompiled[0])];
  std::size_t count = 0;
};

const Available& AvailableTable() {
  static const Available table = [] {
    Available a;
    const std::int64_t supported = hwy::SupportedTargets();
    for (const KernelTarget& t : kCompiled) {
      if (t.block_add != nullptr && ((supported & t.target) != 0 || t.target == kFallbackTarget)) {
        a.targets[a.count++] = t;
      }
    }
    return a;
  }();
  return table;
}

// The best target no better than kAvx2 allows: AVX2 on x86, NEON on Arm
// (fixed-width vectors, no AVX-512 or SVE).
#if HWY_ARCH_X86
constexpr std::int64_t kAvx2PathBest = HWY_AVX2;
#elif HWY_ARCH_ARM_A64
constexpr std::int64_t kAvx2PathBest = HWY_NEON;
#else
constexpr std::int64_t kAvx2PathBest = HWY_STATIC_TARGET;
#endif

}  // namespace

std::span<const KernelTarget> AvailableKernelTargets() {
  const Available& a = AvailableTable();
  return {a.targets, a.count};
}

const KernelTarget& SelectKernelTarget(SimdPath path) {
  const std::span<const KernelTarget> available = AvailableKernelTargets();
  if (path == SimdPath::kPortable) return available.back();
  for (const KernelTarget& t : available) {
    if (path == SimdPath::kAuto || t.target >= kAvx2PathBest) return t;
  }
  return available.back();
}

const char* KernelTargetName(const KernelTarget& target) { return hwy::TargetName(target.target); }

BlockAddFn SelectBlockAdd(SimdPath path) { return SelectKernelTarget(path).block_add; }
BlockAddFn SelectBlockAdd16(SimdPath path) { return SelectKernelTarget(path).block_add16; }
BlockAdd8Fn SelectBlockAdd8(SimdPath path) { return SelectKernelTarget(path).block_add8; }
BatchAddFn SelectBatchAdd(SimdPath path) { return SelectKernelTarget(path).batch_add; }
BatchAdd16Fn SelectBatchAdd16(SimdPath path) { return SelectKernelTarget(path).batch_add16; }

}  // namespace sddpg::runtime::kernels
#endif  // HWY_ONCE
