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

// A file of another reference set beside sddpg/, e.g. "nir/lif_norse.nir" or
// "golden/nengo_loihi_cases.csv": ../shared/reference/<relative>, or
// $SDDPG_SHARED_REFERENCE_DIR/<relative> when set.
inline std::string SharedReferencePath(const std::string& relative) {
  const char* env = std::getenv("SDDPG_SHARED_REFERENCE_DIR");
  const std::filesystem::path dir = env != nullptr ? env : SDDPG_SHARED_REFERENCE_DIR;
  return (dir / relative).string();
}

// True in a CI run: CI is set to anything but "", "0" or "false" (CI systems
// set CI=true). There a test must not pass by skipping.
inline bool RunningInCi() {
  const char* ci = std::getenv("CI");
  if (ci == nullptr) return false;
  const std::string value = ci;
  return !value.empty() && value != "0" && value != "false";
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

// Ends the current test when a reference file or directory is absent: a skip
// naming the path on a developer's machine, a failure naming it in CI (where a
// skip would let a run that tested nothing pass). Use it in a TEST body or in
// SetUp(); a fatal failure or skip in SetUp() keeps the test body from running.
#define SDDPG_REQUIRE_REFERENCE(path)                                                   \
  do {                                                                                  \
    const std::string sddpg_reference_path_ = (path);                                   \
    if (!std::filesystem::exists(sddpg_reference_path_)) {                              \
      if (::sddpg::testing::RunningInCi()) {                                            \
        GTEST_FAIL() << "reference data not found at " << sddpg_reference_path_         \
                     << " (CI is set, so a missing reference fails the test; it ships " \
                        "in ../shared/reference/, or set SDDPG_REFERENCE_DIR or "       \
                        "SDDPG_SHARED_REFERENCE_DIR)";                                  \
      }                                                                                 \
      GTEST_SKIP() << "reference data not found at " << sddpg_reference_path_           \
                   << " (it ships in ../shared/reference/; set SDDPG_REFERENCE_DIR or " \
                      "SDDPG_SHARED_REFERENCE_DIR)";                                    \
    }                                                                                   \
  } while (false)

#endif  // SDDPG_TESTS_TEST_UTIL_H_
