// The server's settings, from a YAML file (configs/server.yaml documents every key) or from
// command-line flags. SIGHUP re-reads the file; only the models are re-applied at run time.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/localizer_options.h"
#include "server/model_spec.h"
#include "util/status.h"

namespace cpfloc::server {

// TLS of the gRPC listener (PEM files). Neither file: plaintext. client_ca_file: mutual TLS.
struct TlsSettings {
  std::string cert_file;       // certificate chain
  std::string key_file;        // its private key
  std::string client_ca_file;  // roots that client certificates must chain to; empty = none asked
  bool enabled() const { return !cert_file.empty() || !key_file.empty(); }
  // "plaintext", "TLS" or "mutual TLS" (for logs).
  const char* mode() const { return !enabled() ? "plaintext" : client_ca_file.empty() ? "TLS" : "mutual TLS"; }
  bool operator==(const TlsSettings&) const = default;
};

// The admin plane: ModelAdmin is served only here (docs/SECURITY.md).
struct AdminSettings {
  // HOST:PORT, or unix:/ABSOLUTE/PATH (a socket of mode 0600); empty = ModelAdmin not served.
  std::string listen;
  TlsSettings tls;  // of the admin listener (TCP); independent of the public one
  // Folders LoadModel / ReloadModel paths must resolve inside; empty = the model repository
  // (none without one).
  std::vector<std::string> allowed_roots;
  bool operator==(const AdminSettings&) const = default;
};

// A client certificate subject (as gRPC prints it, RFC 2253: "CN=fleet,O=Example") and the
// role it gets under mutual TLS.
struct TlsSubjectRole {
  std::string subject;
  std::string role;  // localize, admin or metrics
  bool operator==(const TlsSubjectRole&) const = default;
};

struct AuthSettings {
  std::string tokens_file;  // NAME ROLE sha256:HEX lines (access_tokens.h); empty = no tokens
  std::vector<TlsSubjectRole> tls_subjects;
  // Localization requests one client (token / subject / peer address) may have accepted at
  // once; 0 = no per-client limit.
  uint32_t max_in_flight_per_client = 0;
  bool operator==(const AuthSettings&) const = default;
};

struct ServerConfig {
  std::string listen_address = "127.0.0.1:50051";  // gRPC; port 0 picks a free port
  std::string metrics_listen_address;              // Prometheus /metrics; empty = off
  std::string metrics_token_file;                  // scrapes need one of its tokens; empty = open
  TlsSettings tls;                                 // of the gRPC listener
  AdminSettings admin;
  AuthSettings auth;
  bool reflection = true;                          // serve grpc.reflection on the listeners
  uint32_t workers = 2;                            // pipeline threads
  uint32_t queue_limit = 64;                       // accepted requests waiting beyond the workers
  // Up to this many threads for one query (LocalizerOptions::intra_query_threads) when no
  // request waits in the queue: the request takes 1 + the idle workers' share, capped here.
  // 1 = off (one thread per query, the default).
  uint32_t intra_query_threads = 1;
  // Limits of a request (validation).
  uint32_t max_features_per_request = 20000;
  uint32_t max_image_dimension = 20000;
  uint32_t max_message_bytes = 16 * 1024 * 1024;
  // Hosted models: how many names, how many bytes mapped at once (a reload counts both
  // versions), how many failed config names are listed.
  uint32_t max_models = 64;
  uint64_t max_mapped_bytes = uint64_t{32} << 30;
  uint32_t max_failed_models = 16;
  // Open gRPC connections (plaintext port); one more is closed at once. 0 = automatic: the
  // open-file limit (raised to its hard limit at start) minus a reserve (descriptor_limit.h).
  uint32_t max_connections = 0;
  // A listener whose accept queue stays non-empty this long has stopped accepting: readiness
  // fails and the process exits with code 3 for its supervisor to restart it.
  double listener_stall_seconds = 10;
  // Stop: requests in flight get this long to finish after SIGTERM / SIGINT.
  double shutdown_grace_seconds = 10;
  // Unload / reload: how long an unload waits for requests holding the old version.
  double drain_timeout_seconds = 30;
  // Localizer options of every model: a preset of METHOD.md's table.
  std::string localizer_preset = "dubrovnik";
  // Pose priors and the stream prior (issue 15): localizer.prior_fallback, stream_radius_m,
  // stream_radius_growth_m_per_s, stream_max_radius_m.
  PriorOptions prior;
  bool verify_checksums = true;  // CRC-32C of every section at load
  // Freed memory kept for reuse (util/allocator.h): request buffers of ~1 MB are then not
  // page-faulted in on every call. 0 = the C library's defaults.
  uint32_t retain_freed_memory_mb = 256;
  // Every this many seconds the freed memory the heap keeps is returned to the kernel
  // (server/heap_trimmer.h), and the heap has one arena per 8 workers so that a trim reaches all
  // of it: RSS no longer grows (it swings by the working set; RELIABILITY.md "Soak", run D).
  // 0 = never trim, glibc's arenas (the behaviour before).
  double heap_trim_interval_seconds = 10;
  // Models: a repository folder (<root>/<name>/<version>/model.cpfm, latest version served)
  // and / or an explicit list. A name in both is an error.
  std::string model_repository;
  std::vector<ModelSpec> models;

  std::string config_path;  // the file it was read from; empty for flags

  // InvalidArgument naming the key and its limit.
  Status Validate() const;
  // admin.allowed_roots, or the model repository when none are given.
  std::vector<std::string> AdminRoots() const;
};

// "unix:/run/cpfloc/admin.sock" -> "/run/cpfloc/admin.sock"; empty for other addresses.
std::string UnixSocketPath(const std::string& address);
// HOST:PORT with a loopback host (127.x.x.x, ::1, localhost).
bool IsLoopbackAddress(const std::string& address);

// Parses YAML text; `origin` names the source in error messages.
StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml_text, const std::string& origin);
StatusOr<ServerConfig> LoadServerConfig(const std::string& path);

// The models the config asks for: the repository's latest versions plus the explicit list.
StatusOr<std::vector<ModelSpec>> ResolveModels(const ServerConfig& config);

// "NAME=PATH" (a --model flag) -> spec with version "1".
StatusOr<ModelSpec> ParseModelFlag(const std::string& flag);

}  // namespace cpfloc::server
