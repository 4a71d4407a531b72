// Assertions on Status values, shared by the tests that check error codes
// and messages (gmock is not linked; a substring predicate keeps failure
// messages readable).
#ifndef SDDPG_TESTS_STATUS_MATCHERS_H_
#define SDDPG_TESTS_STATUS_MATCHERS_H_

#include <string>

#include <gtest/gtest.h>

#include "sddpg/base/status.h"

namespace sddpg::testing {

inline ::testing::AssertionResult HasSubstr(const std::string& text, const std::string& substr) {
  if (text.find(substr) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "message: " << text << "\nlacks:   " << substr;
}

}  // namespace sddpg::testing

// `status_expr` (a Status) failed with `want_code` and a message containing
// `want_substr`.
#define EXPECT_STATUS(status_expr, want_code, want_substr)                    \
  do {                                                                        \
    const ::sddpg::Status status_ = (status_expr);                            \
    ASSERT_FALSE(status_.ok()) << "expected an error";                        \
    EXPECT_EQ(status_.code(), want_code) << status_.ToString();               \
    EXPECT_TRUE(::sddpg::testing::HasSubstr(status_.message(), want_substr)); \
  } while (false)

#define ASSERT_OK(expr)                    \
  do {                                     \
    const ::sddpg::Status s_ = (expr);     \
    ASSERT_TRUE(s_.ok()) << s_.ToString(); \
  } while (false)

#define SDDPG_TEST_CONCAT_INNER(a, b) a##b
#define SDDPG_TEST_CONCAT(a, b) SDDPG_TEST_CONCAT_INNER(a, b)
// `decl = value of expr` (a StatusOr), or a fatal failure with its message.
#define ASSERT_OK_AND_ASSIGN(decl, expr)                              \
  auto SDDPG_TEST_CONCAT(status_or_, __LINE__) = (expr);              \
  ASSERT_TRUE(SDDPG_TEST_CONCAT(status_or_, __LINE__).ok())           \
      << SDDPG_TEST_CONCAT(status_or_, __LINE__).status().ToString(); \
  decl = std::move(*SDDPG_TEST_CONCAT(status_or_, __LINE__))

#endif  // SDDPG_TESTS_STATUS_MATCHERS_H_
