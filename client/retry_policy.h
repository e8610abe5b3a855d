// Which gRPC failures are worth another attempt, and how long to wait before it.
#pragma once

#include <cstdint>
#include <string_view>

#include "client/connection_options.h"
#include "util/status.h"

namespace cpfloc::client {

// UNAVAILABLE (server down, restarting or draining) and RESOURCE_EXHAUSTED (its queue is full)
// are transient; everything else would fail the same way again.
bool IsRetryable(StatusCode code);

// The call's HTTP/2 stream ended before the server's status arrived: gRPC itself reports it as
// UNKNOWN "Stream removed" (seen behind HAProxy when a replica was SIGKILLed after it had begun
// to answer: the proxy had forwarded its response headers). The calls the client retries are
// read-only, so this is retried like UNAVAILABLE; an UNKNOWN sent by a server is not.
bool IsBrokenStream(StatusCode code, std::string_view message);

// Seconds to wait before retry number `retry` (1 = the first retry): the exponential backoff
// initial * multiplier^(retry - 1), capped at max_backoff, then scaled into [0.5, 1] of itself
// by `unit_random` in [0, 1) so that many clients do not retry in lockstep.
double BackoffSeconds(const ConnectionOptions& options, uint32_t retry, double unit_random);

}  // namespace cpfloc::client
