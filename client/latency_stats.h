// Latency percentiles of a load run.
#pragma once

#include <cstddef>
#include <vector>

namespace cpfloc::client {

struct LatencySummary {
  size_t count = 0;
  double min_ms = 0.0;
  double mean_ms = 0.0;
  double p50_ms = 0.0;
  double p90_ms = 0.0;
  double p99_ms = 0.0;
  double max_ms = 0.0;
};

// Nearest-rank percentile of sorted values: the smallest value with at least p % of the values
// at or below it (so p50 <= p90 <= p99 <= max always holds and every figure is a measured value).
// 0 for an empty input; p is clamped to [0, 100].
double NearestRankPercentile(const std::vector<double>& sorted_values, double p);

// All zeros for an empty input.
LatencySummary Summarize(std::vector<double> latencies_ms);

}  // namespace cpfloc::client
