// How cpfloc-client reaches a server: the gRPC target, the deadline of each attempt and the
// retry policy for UNAVAILABLE / RESOURCE_EXHAUSTED.
#pragma once

#include <cstdint>
#include <string>

#include "util/status.h"

namespace cpfloc::client {

struct ConnectionOptions {
  // Any gRPC target: HOST:PORT, dns:///host:port, ipv4:127.0.0.1:50051, unix:/run/cpfloc.sock.
  std::string target;
  double deadline_seconds = 30.0;        // per attempt
  uint32_t max_attempts = 4;             // the first try and up to 3 retries
  double initial_backoff_seconds = 0.1;  // before the first retry
  double max_backoff_seconds = 2.0;      // cap of the exponential backoff
  double backoff_multiplier = 2.0;
  bool tls = false;                      // TLS with the system roots (or tls_ca_file)
  std::string tls_ca_file;               // PEM roots; implies tls
  std::string tls_cert_file;             // PEM client certificate (mutual TLS); implies tls
  std::string tls_key_file;              // its private key
  std::string tls_server_name;           // name the server's certificate is checked against
                                         // (default: the target's host); implies tls
  uint32_t max_message_bytes = 64u << 20;  // largest response accepted
  // A file holding the bearer token (its first line): sent as `authorization: Bearer TOKEN`
  // with every call, for a server with auth.tokens_file.
  std::string token_file;
  // The target is the server's admin listener (--admin): ModelAdmin calls, model list with paths.
  bool admin = false;

  bool uses_tls() const {
    return tls || !tls_ca_file.empty() || !tls_cert_file.empty() || !tls_server_name.empty();
  }

  // InvalidArgument naming the flag, the value and the limit.
  Status Validate() const;
};

}  // namespace cpfloc::client
