#include "util/status.h"

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

StatusOr<int> ParsePositive(int v) {
  if (v <= 0) return InvalidArgumentError("value " + std::to_string(v) + " must be > 0");
  return v;
}

Status UseMacros(int v, int* out) {
  CPFLOC_ASSIGN_OR_RETURN(const int parsed, ParsePositive(v));
  CPFLOC_RETURN_IF_ERROR(parsed > 100 ? OutOfRangeError("too big") : Status::Ok());
  *out = parsed;
  return Status::Ok();
}

TEST(StatusTest, CodesAndMessages) {
  const Status s = NotFoundError("model 'x'");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.ToString(), "NOT_FOUND: model 'x'");
  EXPECT_EQ(s.WithContext("loading").message(), "loading: model 'x'");
  EXPECT_EQ(Status::Ok().ToString(), "OK");
}

TEST(StatusTest, MacrosPropagate) {
  int out = 0;
  EXPECT_TRUE(UseMacros(5, &out).ok());
  EXPECT_EQ(out, 5);
  EXPECT_EQ(UseMacros(-1, &out).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(UseMacros(101, &out).code(), StatusCode::kOutOfRange);
}

}  // namespace
}  // namespace cpfloc
