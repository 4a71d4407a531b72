// The AVX-512 block kernel (see block_add.h), compiled for avx512f by a
// function attribute so the rest of the build keeps the baseline ISA.
#include "kernels/block_add.h"

#if SDDPG_X86_DISPATCH
#include <immintrin.h>

// The intrinsics helpers return vector types (ABI note under other -m flags).
#pragma GCC diagnostic ignored "-Wpsabi"

namespace sddpg::runtime::kernels {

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
#pragma GCC diagnostic pop

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_X86_DISPATCH
