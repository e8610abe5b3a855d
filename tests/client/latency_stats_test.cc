#include "client/latency_stats.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace cpfloc::client {
namespace {

TEST(LatencyStats, NearestRankOnOneToHundred) {
  std::vector<double> values;
  for (int i = 1; i <= 100; ++i) values.push_back(i);
  EXPECT_EQ(NearestRankPercentile(values, 50), 50);
  EXPECT_EQ(NearestRankPercentile(values, 90), 90);
  EXPECT_EQ(NearestRankPercentile(values, 99), 99);
  EXPECT_EQ(NearestRankPercentile(values, 100), 100);
  EXPECT_EQ(NearestRankPercentile(values, 0), 1);
  EXPECT_EQ(NearestRankPercentile(values, 150), 100);  // clamped
}

TEST(LatencyStats, FewValuesGiveMeasuredValues) {
  const std::vector<double> values{3.0, 7.0, 11.0};
  EXPECT_EQ(NearestRankPercentile(values, 50), 7.0);
  EXPECT_EQ(NearestRankPercentile(values, 90), 11.0);
  EXPECT_EQ(NearestRankPercentile({}, 50), 0.0);
}

TEST(LatencyStats, SummaryIsOrderedOnRandomSamples) {
  std::mt19937 rng(5);
  std::lognormal_distribution<double> latency(3.0, 0.7);
  for (int n : {1, 2, 7, 100, 1001}) {
    std::vector<double> values;
    for (int i = 0; i < n; ++i) values.push_back(latency(rng));
    const LatencySummary s = Summarize(values);
    EXPECT_EQ(s.count, static_cast<size_t>(n));
    EXPECT_LE(s.min_ms, s.p50_ms);
    EXPECT_LE(s.p50_ms, s.p90_ms);
    EXPECT_LE(s.p90_ms, s.p99_ms);
    EXPECT_LE(s.p99_ms, s.max_ms);
    EXPECT_EQ(s.max_ms, *std::max_element(values.begin(), values.end()));
    EXPECT_GE(s.mean_ms, s.min_ms);
    EXPECT_LE(s.mean_ms, s.max_ms);
    // At least half the samples are at or below p50.
    EXPECT_GE(std::count_if(values.begin(), values.end(), [&](double v) { return v <= s.p50_ms; }) * 2, n);
  }
}

TEST(LatencyStats, EmptySummaryIsZero) {
  const LatencySummary s = Summarize({});
  EXPECT_EQ(s.count, 0u);
  EXPECT_EQ(s.max_ms, 0.0);
}

}  // namespace
}  // namespace cpfloc::client
