#include "client/connection_options.h"

#include <cmath>

namespace cpfloc::client {

namespace {

Status CheckRange(const char* flag, double value, double low, double high) {
  if (!std::isfinite(value) || value < low || value > high) {
    return InvalidArgumentError(std::string(flag) + " is " + std::to_string(value) + "; must be in [" +
                                std::to_string(low) + ", " + std::to_string(high) + "]");
  }
  return Status::Ok();
}

}  // namespace

Status ConnectionOptions::Validate() const {
  if (target.empty()) {
    return InvalidArgumentError(admin ? "--admin is empty; give the server's admin address (unix:/PATH or HOST:PORT)"
                                      : "--server is empty; give HOST:PORT or a gRPC target");
  }
  CPFLOC_RETURN_IF_ERROR(CheckRange("--deadline", deadline_seconds, 0.001, 86400.0));
  if (max_attempts < 1 || max_attempts > 100) {
    return InvalidArgumentError("--attempts is " + std::to_string(max_attempts) + "; must be in [1, 100]");
  }
  CPFLOC_RETURN_IF_ERROR(CheckRange("--backoff", initial_backoff_seconds, 0.0, 60.0));
  CPFLOC_RETURN_IF_ERROR(CheckRange("--max-backoff", max_backoff_seconds, initial_backoff_seconds, 600.0));
  CPFLOC_RETURN_IF_ERROR(CheckRange("backoff multiplier", backoff_multiplier, 1.0, 10.0));
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return InvalidArgumentError(std::string(tls_cert_file.empty() ? "--tls-cert" : "--tls-key") +
                                " is missing; a client certificate needs both --tls-cert and --tls-key");
  }
  if (max_message_bytes < 1024) {
    return InvalidArgumentError("max message size is " + std::to_string(max_message_bytes) +
                                " bytes; must be at least 1024");
  }
  return Status::Ok();
}

}  // namespace cpfloc::client
