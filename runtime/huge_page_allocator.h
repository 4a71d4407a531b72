// An allocator for the engine's large, randomly read tables (internal to the
// runtime library). A step reads a few cache lines at random out of tens of
// MiB of sparse lists (the full chip: 16 MiB), so with 4 KiB pages nearly
// every list costs a TLB miss and a page walk besides its memory access.
// Blocks of at least kHugePageBytes are aligned to 2 MiB and, on Linux,
// marked MADV_HUGEPAGE before anything touches them, so that where the
// kernel's transparent huge pages are enabled ("always" or "madvise") the
// table is mapped with 2 MiB pages. Elsewhere, or for small blocks, it is an
// ordinary allocation aligned to a cache line (kLineBytes: SIMD loads of
// rows that start at multiples of 32 bytes never split a line); the
// contents never depend on it.
#ifndef SDDPG_RUNTIME_HUGE_PAGE_ALLOCATOR_H_
#define SDDPG_RUNTIME_HUGE_PAGE_ALLOCATOR_H_

#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace sddpg::runtime::engine_internal {

inline constexpr std::size_t kHugePageBytes = std::size_t{2} << 20;
inline constexpr std::size_t kLineBytes = 64;

template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr std::size_t kAlign = alignof(T) > kLineBytes ? alignof(T) : kLineBytes;
  HugePageAllocator() = default;
  template <typename U>
  explicit HugePageAllocator(const HugePageAllocator<U>&) {}

  T* allocate(std::size_t n) {
    if (n > static_cast<std::size_t>(-1) / sizeof(T) - kHugePageBytes) throw std::bad_alloc();
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHugePageBytes) {
      return static_cast<T*>(::operator new (bytes, std::align_val_t{kAlign}));
    }
    const std::size_t rounded = (bytes + kHugePageBytes - 1) / kHugePageBytes * kHugePageBytes;
    void* p = std::aligned_alloc(kHugePageBytes, rounded);
    if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    (void)madvise(p, rounded, MADV_HUGEPAGE);  // advice only: refused means 4 KiB pages
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) {
    if (n * sizeof(T) < kHugePageBytes) {
      ::operator delete (p, std::align_val_t{kAlign});
    } else {
      std::free(p);
    }
  }
  template <typename U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
};

}  // namespace sddpg::runtime::engine_internal

#endif  // SDDPG_RUNTIME_HUGE_PAGE_ALLOCATOR_H_
