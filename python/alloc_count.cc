// A heap-allocation counter for the tests that check that Controller.act
// allocates nothing on the C++ side (tests/alloc_counter.cc does the same
// for the C++ tests). The module's own operator new (the extension's
// symbols are local to it, so no other library is affected) counts while
// counting is on: one relaxed atomic load per allocation otherwise.
#include <atomic>
#include <cstdlib>
#include <new>

#include <pybind11/pybind11.h>

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};

void* Allocate(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

}  // namespace

void* operator new(std::size_t size) { return Allocate(size); }
void* operator new[](std::size_t size) { return Allocate(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return Allocate(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return Allocate(size);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace sddpg::python {

void RegisterAllocationCounter(pybind11::module_& testing) {
  testing.def(
      "count_allocations",
      [](const pybind11::function& fn) {
        g_allocations = 0;
        g_counting = true;
        try {
          fn();
        } catch (...) {
          g_counting = false;
          throw;
        }
        g_counting = false;
        return g_allocations.load();
      },
      pybind11::arg("fn"),
      "Calls fn() and returns the C++ heap allocations (operator new) made by this module "
      "meanwhile. For tests; Python's own allocations are not counted (use tracemalloc).");
}

}  // namespace sddpg::python
