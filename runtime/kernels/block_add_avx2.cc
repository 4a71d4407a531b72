// The AVX2 block kernel (see block_add.h), compiled for avx2 by a function
// attribute so the rest of the build keeps the baseline ISA.
#include "kernels/block_add.h"

#if SDDPG_X86_DISPATCH
#include <immintrin.h>

// The intrinsics helpers return vector types (ABI note under other -m flags).
#pragma GCC diagnostic ignored "-Wpsabi"

namespace sddpg::runtime::kernels {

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

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_X86_DISPATCH
