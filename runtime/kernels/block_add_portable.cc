// The portable block kernel: GCC vector types only, multi-versioned for AVX2
// and the x86-64 baseline (see block_add.h).
#include <cstring>

#include "kernels/block_add.h"

// The helpers return vector types; GCC notes that their ABI would differ
// under other -m flags. They are internal and always inlined.
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#if SDDPG_X86_DISPATCH
#define SDDPG_BLOCK_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SDDPG_BLOCK_CLONES
#endif

namespace sddpg::runtime::kernels {
namespace {

typedef std::uint32_t U32x8 __attribute__((vector_size(32)));
typedef std::int32_t I32x8 __attribute__((vector_size(32)));
typedef std::int16_t I16x8 __attribute__((vector_size(16)));

__attribute__((always_inline)) inline U32x8 Widen8(const std::int16_t* p) {
  I16x8 x;
  std::memcpy(&x, p, sizeof(x));
  return reinterpret_cast<U32x8>(__builtin_convertvector(x, I32x8));
}

}  // namespace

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

}  // namespace sddpg::runtime::kernels
