#include "alloc_counter.h"

#include <cstdlib>
#include <new>

namespace sddpg::testing {
std::atomic<bool> g_count_allocs{false};
std::atomic<long> g_allocs{0};
}  // namespace sddpg::testing

// The array forms default to these.
void* operator new(std::size_t n) {
  if (sddpg::testing::g_count_allocs.load(std::memory_order_relaxed)) {
    sddpg::testing::g_allocs.fetch_add(1);
  }
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
// The nothrow forms (std::stable_sort's temporary buffer uses them) must come
// from the same malloc, or the deletes above free what another new allocated.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  if (sddpg::testing::g_count_allocs.load(std::memory_order_relaxed)) {
    sddpg::testing::g_allocs.fetch_add(1);
  }
  return std::malloc(n == 0 ? 1 : n);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
