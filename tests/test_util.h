// Helpers shared by the tests: where the third-party reference data is, and a
// scratch directory per test.
#ifndef SDDPG_TESTS_TEST_UTIL_H_
#define SDDPG_TESTS_TEST_UTIL_H_

#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace sddpg::testing {

// ../shared/reference/sddpg, or $SDDPG_REFERENCE_DIR when set.
inline std::string ReferencePath(const std::string& file) {
  const char* env = std::getenv("SDDPG_REFERENCE_DIR");
  const std::filesystem::path dir = env != nullptr ? env : SDDPG_REFERENCE_DIR;
  return (dir / file).string();
}

// A fresh, empty directory unique to the running test. Each call empties it
// again, so call it once per test and keep the path.
inline std::string TestTempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path dir = std::filesystem::path(SDDPG_TEST_TMPDIR) /
                              (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace sddpg::testing

// Skips the current test, with a message, when a reference file is absent.
#define SDDPG_REQUIRE_REFERENCE(path)                                                      \
  do {                                                                                     \
    if (!std::filesystem::exists(path)) {                                                  \
      GTEST_SKIP() << "reference data not found at " << (path)                             \
                   << " (it ships in ../shared/reference/sddpg; set SDDPG_REFERENCE_DIR)"; \
    }                                                                                      \
  } while (false)

#endif  // SDDPG_TESTS_TEST_UTIL_H_
