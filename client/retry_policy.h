// Which gRPC failures are worth another attempt, and how long to wait before it.
#pragma once

#include <cstdint>

#include "client/connection_options.h"
#include "util/status.h"

namespace cpfloc::client {

// UNAVAILABLE (server down, restarting or draining) and RESOURCE_EXHAUSTED (its queue is full)
// are transient; everything else would fail the same way again.
bool IsRetryable(StatusCode code);

// Seconds to wait before retry number `retry` (1 = the first retry): the exponential backoff
// initial * multiplier^(retry - 1), capped at max_backoff, then scaled into [0.5, 1] of itself
// by `unit_random` in [0, 1) so that many clients do not retry in lockstep.
double BackoffSeconds(const ConnectionOptions& options, uint32_t retry, double unit_random);

}  // namespace cpfloc::client
