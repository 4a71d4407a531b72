// Shared by the engine's test files: an Engine that must build, and a
// compartment's state that must exist (each failure is a test failure).
#ifndef SDDPG_TESTS_ENGINE_TEST_UTIL_H_
#define SDDPG_TESTS_ENGINE_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <cstdint>
#include <utility>

#include "sddpg/runtime/engine.h"

namespace sddpg::runtime::engine_test {

inline Engine MakeEngine(const ir::Program& p, const EngineOptions& o = {}) {
  auto e = Engine::Create(p, o);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  return std::move(e).value();
}

inline loihi::CompartmentState State(const Engine& e, std::uint32_t core, std::uint32_t c) {
  auto s = e.compartment_state(core, c);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? *s : loihi::CompartmentState{};
}

}  // namespace sddpg::runtime::engine_test

#endif  // SDDPG_TESTS_ENGINE_TEST_UTIL_H_
