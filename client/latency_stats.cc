#include "client/latency_stats.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace cpfloc::client {

double NearestRankPercentile(const std::vector<double>& sorted_values, double p) {
  if (sorted_values.empty()) return 0.0;
  const double clamped = std::clamp(p, 0.0, 100.0);
  const double rank = std::ceil(clamped / 100.0 * static_cast<double>(sorted_values.size()));
  const size_t index = rank < 1.0 ? 0 : static_cast<size_t>(rank) - 1;
  return sorted_values[std::min(index, sorted_values.size() - 1)];
}

LatencySummary Summarize(std::vector<double> latencies_ms) {
  LatencySummary summary;
  if (latencies_ms.empty()) return summary;
  std::sort(latencies_ms.begin(), latencies_ms.end());
  summary.count = latencies_ms.size();
  summary.min_ms = latencies_ms.front();
  summary.max_ms = latencies_ms.back();
  summary.mean_ms = std::accumulate(latencies_ms.begin(), latencies_ms.end(), 0.0) /
                    static_cast<double>(latencies_ms.size());
  summary.p50_ms = NearestRankPercentile(latencies_ms, 50.0);
  summary.p90_ms = NearestRankPercentile(latencies_ms, 90.0);
  summary.p99_ms = NearestRankPercentile(latencies_ms, 99.0);
  return summary;
}

}  // namespace cpfloc::client
