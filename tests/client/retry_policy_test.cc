#include "client/retry_policy.h"

#include <gtest/gtest.h>

namespace cpfloc::client {
namespace {

TEST(RetryPolicy, OnlyTransientCodesAreRetried) {
  EXPECT_TRUE(IsRetryable(StatusCode::kUnavailable));
  EXPECT_TRUE(IsRetryable(StatusCode::kResourceExhausted));
  for (StatusCode code : {StatusCode::kOk, StatusCode::kInvalidArgument, StatusCode::kNotFound,
                          StatusCode::kDeadlineExceeded, StatusCode::kInternal, StatusCode::kCancelled}) {
    EXPECT_FALSE(IsRetryable(code)) << StatusCodeName(code);
  }
}

// A stream that ended without the server's status (gRPC's own UNKNOWN "Stream removed") is
// retried; an UNKNOWN with any other message came from a server and is not.
TEST(RetryPolicy, OnlyGrpcsOwnBrokenStreamIsRetriedAmongUnknowns) {
  EXPECT_TRUE(IsBrokenStream(StatusCode::kUnknown, "Stream removed"));
  EXPECT_FALSE(IsBrokenStream(StatusCode::kUnknown, "the handler threw"));
  EXPECT_FALSE(IsBrokenStream(StatusCode::kUnknown, ""));
  EXPECT_FALSE(IsBrokenStream(StatusCode::kInternal, "Stream removed"));
  EXPECT_FALSE(IsBrokenStream(StatusCode::kCancelled, "Stream removed"));
}

TEST(RetryPolicy, BackoffGrowsExponentiallyUpToTheCap) {
  ConnectionOptions options;
  options.initial_backoff_seconds = 0.1;
  options.backoff_multiplier = 2.0;
  options.max_backoff_seconds = 0.5;
  // unit_random just below 1: no jitter reduction.
  const double r = 1.0 - 1e-12;
  EXPECT_NEAR(BackoffSeconds(options, 1, r), 0.1, 1e-9);
  EXPECT_NEAR(BackoffSeconds(options, 2, r), 0.2, 1e-9);
  EXPECT_NEAR(BackoffSeconds(options, 3, r), 0.4, 1e-9);
  EXPECT_NEAR(BackoffSeconds(options, 4, r), 0.5, 1e-9);
  EXPECT_NEAR(BackoffSeconds(options, 60, r), 0.5, 1e-9);
  EXPECT_EQ(BackoffSeconds(options, 0, r), 0.0);
}

TEST(RetryPolicy, JitterStaysWithinHalfToFullDelay) {
  ConnectionOptions options;
  for (uint32_t retry = 1; retry <= 6; ++retry) {
    const double full = BackoffSeconds(options, retry, 1.0 - 1e-12);
    for (double u : {0.0, 0.25, 0.5, 0.75, 0.999}) {
      const double delay = BackoffSeconds(options, retry, u);
      EXPECT_GE(delay, 0.5 * full - 1e-12);
      EXPECT_LE(delay, full + 1e-12);
    }
  }
}

TEST(ConnectionOptions, ValidateNamesTheBadFlag) {
  ConnectionOptions options;
  EXPECT_NE(options.Validate().message().find("--server"), std::string::npos);
  options.target = "127.0.0.1:1";
  EXPECT_TRUE(options.Validate().ok());
  options.deadline_seconds = 0;
  EXPECT_NE(options.Validate().message().find("--deadline"), std::string::npos);
  options.deadline_seconds = 1;
  options.max_attempts = 0;
  EXPECT_NE(options.Validate().message().find("--attempts"), std::string::npos);
  options.max_attempts = 3;
  options.max_backoff_seconds = 0.01;  // below the initial backoff
  EXPECT_NE(options.Validate().message().find("--max-backoff"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::client
