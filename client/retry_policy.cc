#include "client/retry_policy.h"

#include <algorithm>
#include <cmath>

namespace cpfloc::client {

bool IsRetryable(StatusCode code) {
  return code == StatusCode::kUnavailable || code == StatusCode::kResourceExhausted;
}

bool IsBrokenStream(StatusCode code, std::string_view message) {
  return code == StatusCode::kUnknown && message == "Stream removed";
}

double BackoffSeconds(const ConnectionOptions& options, uint32_t retry, double unit_random) {
  if (retry == 0) return 0.0;
  const double exponent = static_cast<double>(retry - 1);
  const double uncapped = options.initial_backoff_seconds * std::pow(options.backoff_multiplier, exponent);
  const double capped = std::min(uncapped, options.max_backoff_seconds);
  const double jitter = 0.5 + 0.5 * std::clamp(unit_random, 0.0, 1.0);
  return capped * jitter;
}

}  // namespace cpfloc::client
