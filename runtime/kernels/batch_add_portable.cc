// The portable batched delivery kernel (batch_add.h): GCC vector types,
// multi-versioned for AVX2 and the x86-64 baseline; and the selector.
#include <cstring>

#include "kernels/batch_add.h"

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#if SDDPG_X86_DISPATCH
#define SDDPG_BATCH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SDDPG_BATCH_CLONES
#endif

namespace sddpg::runtime::kernels {
namespace {

typedef std::uint32_t U32x16 __attribute__((vector_size(64)));
// Lanes one U32x16 holds: half of kBatchLaneQuantum, so each quantum of
// lanes is two vectors (stepping by the quantum would skip lanes 16..31 of
// every 32).
constexpr std::uint32_t kLanesPerU32x16 = 16;
typedef std::uint16_t U16x32 __attribute__((vector_size(64)));

__attribute__((always_inline)) inline U32x16 Load(const std::uint32_t* p) {
  U32x16 x;
  std::memcpy(&x, p, sizeof(x));
  return x;
}
__attribute__((always_inline)) inline void Store(std::uint32_t* p, U32x16 x) {
  std::memcpy(p, &x, sizeof(x));
}

}  // namespace

// Four targets by 16 lanes of accumulators stay in registers over all rows.
SDDPG_BATCH_CLONES
void BatchAddPortable(const std::int32_t* __restrict w, const std::uint32_t* rows,
                      const std::uint32_t* mask_offset, const std::uint32_t* masks,
                      std::uint16_t* bits, std::size_t count, std::uint32_t len,
                      std::uint32_t lanes, std::uint32_t* __restrict qq) {
  (void)bits;
  std::uint32_t j = 0;
  for (; j + 4 <= len; j += 4) {
    std::uint32_t* q0 = qq + std::size_t{j} * lanes;
    for (std::uint32_t b = 0; b < lanes; b += kLanesPerU32x16) {
      U32x16 a0 = Load(q0 + b);
      U32x16 a1 = Load(q0 + lanes + b);
      U32x16 a2 = Load(q0 + 2 * lanes + b);
      U32x16 a3 = Load(q0 + 3 * lanes + b);
      for (std::size_t r = 0; r < count; ++r) {
        const U32x16 m = Load(masks + mask_offset[r] + b);
        const std::int32_t* row = w + rows[r] + j;
        a0 += static_cast<std::uint32_t>(row[0]) & m;
        a1 += static_cast<std::uint32_t>(row[1]) & m;
        a2 += static_cast<std::uint32_t>(row[2]) & m;
        a3 += static_cast<std::uint32_t>(row[3]) & m;
      }
      Store(q0 + b, a0);
      Store(q0 + lanes + b, a1);
      Store(q0 + 2 * lanes + b, a2);
      Store(q0 + 3 * lanes + b, a3);
    }
  }
  for (; j < len; ++j) {
    std::uint32_t* q0 = qq + std::size_t{j} * lanes;
    for (std::uint32_t b = 0; b < lanes; b += kLanesPerU32x16) {
      U32x16 a = Load(q0 + b);
      for (std::size_t r = 0; r < count; ++r) {
        a += static_cast<std::uint32_t>(w[rows[r] + j]) & Load(masks + mask_offset[r] + b);
      }
      Store(q0 + b, a);
    }
  }
}

// Row by row (each row's lane masks narrowed once), 32 lanes of 16-bit
// accumulators a vector; q stays in L1 across the rows.
SDDPG_BATCH_CLONES
void BatchAdd16Portable(const std::int16_t* __restrict w, const std::uint32_t* rows,
                        const std::uint32_t* mask_offset, const std::uint32_t* masks,
                        std::uint32_t* bits, std::size_t count, std::uint32_t len,
                        std::uint32_t lanes, std::uint16_t* __restrict qq) {
  (void)bits;
  for (std::size_t r = 0; r < count; ++r) {
    const std::int16_t* row = w + rows[r];
    for (std::uint32_t b = 0; b < lanes; b += 32) {
      U16x32 m;
      const std::uint32_t* m32 = masks + mask_offset[r] + b;
      for (int i = 0; i < 32; ++i) m[i] = static_cast<std::uint16_t>(m32[i]);
      for (std::uint32_t j = 0; j < len; ++j) {
        if (row[j] == 0) continue;
        std::uint16_t* q = qq + std::size_t{j} * lanes + b;
        U16x32 a;
        std::memcpy(&a, q, sizeof(a));
        a += static_cast<std::uint16_t>(row[j]) & m;
        std::memcpy(q, &a, sizeof(a));
      }
    }
  }
}

BatchAdd16Fn SelectBatchAdd16(SimdPath path) {
#if SDDPG_X86_DISPATCH
  if (path == SimdPath::kAuto && __builtin_cpu_supports("avx512bw")) return &BatchAdd16Avx512;
  if (path != SimdPath::kPortable && __builtin_cpu_supports("avx2")) return &BatchAdd16Avx2;
#endif
  (void)path;
  return &BatchAdd16Portable;
}

BatchAddFn SelectBatchAdd(SimdPath path) {
#if SDDPG_X86_DISPATCH
  if (path == SimdPath::kAuto && __builtin_cpu_supports("avx512f")) return &BatchAddAvx512;
#endif
  (void)path;
  return &BatchAddPortable;
}

}  // namespace sddpg::runtime::kernels
