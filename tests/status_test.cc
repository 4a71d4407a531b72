#include "sddpg/base/status.h"

#include <gtest/gtest.h>

namespace sddpg {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2 != 0) return InvalidArgumentError(std::to_string(x) + " is odd");
  return x / 2;
}

Status Quarter(int x, int* out) {
  ASSIGN_OR_RETURN(const int half, Half(x));
  ASSIGN_OR_RETURN(*out, Half(half));
  return OkStatus();
}

TEST(StatusTest, OkHasNoMessage) {
  const Status s;
  EXPECT_TRUE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kOk);
  EXPECT_EQ(s.ToString(), "OK");
}

TEST(StatusTest, ErrorCarriesCodeAndMessage) {
  const Status s = ResourceExhaustedError("core 3: Input axons (5000) exceeded max (4096)");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(s.ToString(), "ResourceExhausted: core 3: Input axons (5000) exceeded max (4096)");
}

TEST(StatusTest, WithContextPrefixesOnlyErrors) {
  EXPECT_TRUE(OkStatus().WithContext("x.p").ok());
  const Status s = DataLossError("bad opcode").WithContext("x.p");
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_EQ(s.message(), "x.p: bad opcode");
}

TEST(StatusTest, AssignOrReturnPropagatesTheFirstError) {
  int out = -1;
  EXPECT_TRUE(Quarter(12, &out).ok());
  EXPECT_EQ(out, 3);
  const Status odd_half = Quarter(6, &out);  // 6 / 2 = 3 is odd
  EXPECT_EQ(odd_half.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(odd_half.message(), "3 is odd");
  EXPECT_EQ(Quarter(5, &out).message(), "5 is odd");
}

TEST(StatusTest, StatusOrHoldsValueOrStatus) {
  StatusOr<std::string> value = std::string("lnet");
  ASSERT_TRUE(value.ok());
  EXPECT_EQ(*value, "lnet");
  EXPECT_EQ(value->size(), 4u);
  StatusOr<std::string> error = NotFoundError("missing");
  EXPECT_FALSE(error.ok());
  EXPECT_EQ(error.status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace sddpg
