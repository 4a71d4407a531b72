// The AVX2 16-bit batched delivery kernel (batch_add.h): each row's lane
// masks narrowed once to 16-bit masks, then AND and add of a broadcast
// weight, 4 targets x 32 lanes of accumulators in registers while the rows
// stream past. Compiled for avx2 by function attributes so the rest of the
// build keeps the baseline ISA.
#include "kernels/batch_add.h"

#if SDDPG_X86_DISPATCH
#include <immintrin.h>

#pragma GCC diagnostic ignored "-Wpsabi"

namespace sddpg::runtime::kernels {
namespace {

constexpr int kTargets = 4;

// Targets j .. j + Targets - 1, lanes b .. b + 16 * Chunks - 1; m16 holds
// each row's 16-bit lane masks (row r at m16 + r * lanes).
template <int Chunks, int Targets>
__attribute__((target("avx2"), always_inline)) inline void Tile(
    const std::int16_t* __restrict w, const std::uint32_t* rows, const __m256i* m16,
    std::size_t count, std::uint32_t j, std::uint32_t lanes, std::uint32_t b,
    std::uint16_t* __restrict qq) {
  __m256i acc[Targets][Chunks];
  for (int t = 0; t < Targets; ++t) {
    for (int c = 0; c < Chunks; ++c) {
      acc[t][c] = _mm256_loadu_si256(
          reinterpret_cast<const __m256i*>(qq + std::size_t(j + t) * lanes + b + 16 * c));
    }
  }
  const std::size_t vectors_per_row = lanes / 16;
  for (std::size_t r = 0; r < count; ++r) {
    __m256i m[Chunks];
    for (int c = 0; c < Chunks; ++c) {
      m[c] = _mm256_loadu_si256(m16 + r * vectors_per_row + b / 16 + c);
    }
    const std::int16_t* row = w + rows[r] + j;
    for (int t = 0; t < Targets; ++t) {
      const __m256i x = _mm256_set1_epi16(row[t]);
      for (int c = 0; c < Chunks; ++c) {
        acc[t][c] = _mm256_add_epi16(acc[t][c], _mm256_and_si256(x, m[c]));
      }
    }
  }
  for (int t = 0; t < Targets; ++t) {
    for (int c = 0; c < Chunks; ++c) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(qq + std::size_t(j + t) * lanes + b + 16 * c),
                          acc[t][c]);
    }
  }
}

template <int Targets>
__attribute__((target("avx2"), always_inline)) inline void Targets16(
    const std::int16_t* __restrict w, const std::uint32_t* rows, const __m256i* m16,
    std::size_t count, std::uint32_t j, std::uint32_t lanes, std::uint16_t* __restrict qq) {
  for (std::uint32_t b = 0; b < lanes; b += 32) {
    Tile<2, Targets>(w, rows, m16, count, j, lanes, b, qq);
  }
}

}  // namespace

__attribute__((target("avx2"))) void BatchAdd16Avx2(
    const std::int16_t* __restrict w, const std::uint32_t* rows, const std::uint32_t* mask_offset,
    const std::uint32_t* masks, std::uint32_t* bits, std::size_t count, std::uint32_t len,
    std::uint32_t lanes, std::uint16_t* __restrict qq) {
  // Narrow every row's 32-bit lane masks (0 / ~0, so saturation keeps them)
  // to 16 bits, in lane order: packs interleaves 128-bit halves, the
  // permute puts them back.
  __m256i* m16 = reinterpret_cast<__m256i*>(bits);
  const std::size_t vectors_per_row = lanes / 16;
  for (std::size_t r = 0; r < count; ++r) {
    const std::uint32_t* m = masks + mask_offset[r];
    for (std::size_t v = 0; v < vectors_per_row; ++v) {
      const __m256i lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(m + 16 * v));
      const __m256i hi = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(m + 16 * v + 8));
      _mm256_storeu_si256(m16 + r * vectors_per_row + v,
                          _mm256_permute4x64_epi64(_mm256_packs_epi32(lo, hi), 0xD8));
    }
  }
  std::uint32_t j = 0;
  for (; j + kTargets <= len; j += kTargets) {
    Targets16<kTargets>(w, rows, m16, count, j, lanes, qq);
  }
  for (; j < len; ++j) Targets16<1>(w, rows, m16, count, j, lanes, qq);
}

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_X86_DISPATCH
