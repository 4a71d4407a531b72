// The delivery block kernel with 16-bit partial sums (see block_add.h,
// SelectBlockAdd16): one source in GCC vector types, built three times on
// x86-64 (x86-64-v4, AVX2, the baseline) by function attributes, each with
// its register width, and once for NEON on arm64, so SelectBlockAdd16 can
// honour SimdPath.
#include <cstring>

#include "kernels/block_add.h"

// The helpers return vector types; GCC notes that their ABI would differ
// under other -m flags. They are internal and always inlined.
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace sddpg::runtime::kernels {
namespace {

// int16 lanes in one register of each build: 32 (zmm, x86-64-v4), 16
// (ymm, AVX2), 8 (xmm on the x86-64 baseline, NEON on arm64).
typedef std::int16_t I16x32 __attribute__((vector_size(64)));
typedef std::int16_t I16x16 __attribute__((vector_size(32)));
typedef std::int16_t I16x8 __attribute__((vector_size(16)));

template <typename V>
__attribute__((always_inline)) inline V Load(const std::int16_t* p) {
  V x;
  std::memcpy(&x, p, sizeof(x));
  return x;
}

// q[0, n) += the n partial sums, sign-extended: q modulo 2^16 gains exactly
// what the rows sum to modulo 2^16. Once per chunk, not per row.
template <int n>
__attribute__((always_inline)) inline void AddInto(std::uint32_t* __restrict q,
                                                   const std::int16_t* __restrict sums) {
  for (int i = 0; i < n; ++i) q[i] += static_cast<std::uint32_t>(std::int32_t{sums[i]});
}

// Columns in chunks of four registers of partial sums, which stay in
// registers over the whole block; then register-wide chunks; then scalars.
template <typename V>
__attribute__((always_inline)) inline void BlockAdd16Body(const std::int16_t* __restrict w,
                                                          const std::uint32_t* rows,
                                                          std::size_t count, std::uint32_t len,
                                                          std::uint32_t* __restrict qq) {
  constexpr int kLanes = sizeof(V) / sizeof(std::int16_t);
  constexpr int kChunk = 4 * kLanes;
  alignas(64) std::int16_t sums[kChunk];
  std::uint32_t j = 0;
  for (; j + kChunk <= len; j += kChunk) {
    V a0 = {};
    V a1 = {};
    V a2 = {};
    V a3 = {};
    for (std::size_t r = 0; r < count; ++r) {
      const std::int16_t* row = w + rows[r] + j;
      a0 += Load<V>(row);
      a1 += Load<V>(row + kLanes);
      a2 += Load<V>(row + 2 * kLanes);
      a3 += Load<V>(row + 3 * kLanes);
    }
    std::memcpy(sums, &a0, sizeof(V));
    std::memcpy(sums + kLanes, &a1, sizeof(V));
    std::memcpy(sums + 2 * kLanes, &a2, sizeof(V));
    std::memcpy(sums + 3 * kLanes, &a3, sizeof(V));
    AddInto<kChunk>(qq + j, sums);
  }
  for (; j + kLanes <= len; j += kLanes) {
    V a = {};
    for (std::size_t r = 0; r < count; ++r) a += Load<V>(w + rows[r] + j);
    std::memcpy(sums, &a, sizeof(V));
    AddInto<kLanes>(qq + j, sums);
  }
  for (; j < len; ++j) {
    std::uint32_t acc = qq[j];
    for (std::size_t r = 0; r < count; ++r) acc += static_cast<std::uint32_t>(w[rows[r] + j]);
    qq[j] = acc;
  }
}

}  // namespace

void BlockAdd16Portable(const std::int16_t* __restrict w, const std::uint32_t* rows,
                        std::size_t count, std::uint32_t len, std::uint32_t* __restrict qq) {
  BlockAdd16Body<I16x8>(w, rows, count, len, qq);
}

#if SDDPG_X86_DISPATCH
__attribute__((target("avx2"))) void BlockAdd16Avx2(const std::int16_t* __restrict w,
                                                    const std::uint32_t* rows, std::size_t count,
                                                    std::uint32_t len,
                                                    std::uint32_t* __restrict qq) {
  BlockAdd16Body<I16x16>(w, rows, count, len, qq);
}

__attribute__((target("arch=x86-64-v4"))) void BlockAdd16Avx512(const std::int16_t* __restrict w,
                                                                const std::uint32_t* rows,
                                                                std::size_t count,
                                                                std::uint32_t len,
                                                                std::uint32_t* __restrict qq) {
  BlockAdd16Body<I16x16>(w, rows, count, len, qq);
}
#endif

BlockAddFn SelectBlockAdd16(SimdPath path) {
#if SDDPG_X86_DISPATCH
  if (path == SimdPath::kAuto && __builtin_cpu_supports("avx512bw")) return &BlockAdd16Avx512;
  if (path != SimdPath::kPortable && __builtin_cpu_supports("avx2")) return &BlockAdd16Avx2;
#endif
  (void)path;
  return &BlockAdd16Portable;
}

}  // namespace sddpg::runtime::kernels
