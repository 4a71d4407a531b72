// Heap-allocation counting for the tests that check "no allocation per
// step / per call". A binary that links alloc_counter.cc has the global
// operator new replaced; it counts only while g_count_allocs is true.
#ifndef SDDPG_TESTS_ALLOC_COUNTER_H_
#define SDDPG_TESTS_ALLOC_COUNTER_H_

#include <atomic>

namespace sddpg::testing {

extern std::atomic<bool> g_count_allocs;
extern std::atomic<long> g_allocs;

}  // namespace sddpg::testing

#endif  // SDDPG_TESTS_ALLOC_COUNTER_H_
