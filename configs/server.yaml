# cpfloc-server configuration (cpfloc-server --config configs/server.yaml).
# Every key is optional; the values shown are the defaults unless marked "example".
# Command-line flags (--listen, --workers, --model NAME=PATH, ...) override this file.
# SIGHUP re-reads the file and applies the `models` section (load / reload / unload); the other
# keys take effect at the next start.

# gRPC listen address. Port 0 picks a free port (the chosen one is logged and written to
# --port-file). Use 0.0.0.0:50051 to accept connections from other machines.
listen: 127.0.0.1:50051

# Prometheus metrics over HTTP (GET /metrics). Empty or absent: no metrics listener.
metrics_listen: 127.0.0.1:9464          # example

# Threads running the localization pipeline. One query keeps one core busy; use the core count.
workers: 2

# Requests accepted beyond the busy workers. Past workers + queue_limit a request is refused at
# once with RESOURCE_EXHAUSTED (clients should back off and retry).
queue_limit: 64

# Threads one query may use (quantization, embedding, matching) when no request is queued: 1 +
# the idle workers, at most this. 1 = one thread per query. Same results either way.
intra_query_threads: 1

# SIGTERM / SIGINT: seconds the requests in flight get to finish before they are cancelled.
shutdown_grace_seconds: 10

# A gRPC listener whose accept queue stays non-empty this long has stopped accepting (gRPC's own
# TLS listener dies after one EMFILE): readiness fails (/healthz 503, health NOT_SERVING) and the
# process exits with code 3 so that its supervisor restarts it.
listener_stall_seconds: 10

# Unload / reload: seconds an unload waits for the requests still using the old version.
drain_timeout_seconds: 30

# Freed memory (MB) the server keeps for reuse instead of returning it to the kernel at once.
# Requests are ~1 MB each; with the C library's default (0 here) every request's buffers are
# mapped and page-faulted in anew: +2.2 ms per castle request on a VM (docs/SERVER.md).
retain_freed_memory_mb: 256

# Seconds between checks (off the request path) that return the heap's freed memory beyond
# retain_freed_memory_mb to the kernel, so that RSS does not grow with fragmentation; the heap
# then has one arena per 8 workers, which a trim reaches whole. Below the budget freed buffers
# are reused. 0: never trim and glibc's arenas (RSS then grows with
# fragmentation: +24-32 % over a 30-minute soak, docs/RELIABILITY.md).
heap_trim_interval_seconds: 10

# TLS for the gRPC listener (PEM files). Absent: plaintext, for loopback and trusted networks
# only. client_ca_file: mutual TLS, every client must present a certificate signed by it.
# tls:                                   # example
#   cert_file: /etc/cpfloc/tls/server.pem
#   key_file: /etc/cpfloc/tls/server.key
#   client_ca_file: /etc/cpfloc/tls/clients-ca.pem

# The admin plane (docs/SECURITY.md): ModelAdmin (load / unload / reload) is served only here;
# absent, it is not served at all (UNIMPLEMENTED on the public port). A Unix socket is created
# with mode 0600; a TCP address has its own TLS (admin.tls) and, off loopback, needs credentials.
# admin:                                 # example
#   listen: unix:/run/cpfloc/admin.sock
#   allowed_roots: [/var/lib/cpfloc/models]   # LoadModel paths; default: models.repository
#   tls: {cert_file: ..., key_file: ..., client_ca_file: ...}

# Authentication (docs/SECURITY.md). tokens_file: NAME ROLE sha256:HEX lines (roles localize,
# admin, metrics); every Localization / ModelAdmin call then needs `authorization: Bearer TOKEN`.
# tls_subjects: with mutual TLS, a client certificate subject stands for a role. Re-read on SIGHUP.
# auth:                                  # example
#   tokens_file: /etc/cpfloc/tokens
#   tls_subjects:
#     - {subject: "CN=fleet-gateway,O=Example Corp", role: localize}
#   max_in_flight_per_client: 8          # default 0: no per-client limit

# Scrapes of /metrics need a token (role metrics or admin) of this file. Default: open.
# metrics:                               # example
#   token_file: /etc/cpfloc/metrics-tokens

# gRPC server reflection (grpcurl list / describe); open without a token.
reflection: true

limits:
  # Models hosted at once; bytes of model files mapped at once (a reload counts both versions);
  # failed config models listed (failed ModelAdmin loads are never listed).
  max_models: 64
  max_mapped_bytes: 34359738368          # 32 GiB
  max_failed_models: 16
  # Keypoints per request (a phone image rarely needs more than 8k).
  max_features_per_request: 20000
  # Image width and height, pixels.
  max_image_dimension: 20000
  # Largest gRPC message, bytes (a feature costs 136 bytes: 8 of keypoint, 128 of descriptor).
  max_message_bytes: 16777216
  # Open gRPC connections (plaintext port); one more is closed at once and its client retries.
  # 0: automatic, the open-file limit (raised to the hard limit at start) minus a quarter
  # (at least 64) kept for model files, metrics and gRPC itself.
  max_connections: 0

localizer:
  # Option preset of the paper's table (docs/METHOD.md): dubrovnik (default), robotcar, aachen, sf0.
  preset: dubrovnik
  # Verify every section's CRC-32C when a model is opened (a few tens of ms per large model).
  verify_checksums: true
  # Pose priors (issue 15, docs/LOCALIZER.md "Pose priors"): retry a failed prior-restricted
  # attempt as the global search; LocalizeStream's prior from the last localized frame: radius
  # stream_radius_m + stream_radius_growth_m_per_s x seconds since that frame, at most
  # stream_max_radius_m. prior_hamming_slack: step 2's Hamming threshold may grow by this many
  # bits inside a prior's region (within the whole map's match count at tau): more true matches
  # for noisy frames (a vehicle stream: more frames localized on the hard trajectory); 0 = off.
  # prior_slack_on_failure_only: the slack only in a second restricted attempt after the one at
  # tau failed, so a frame that localizes at tau pays nothing for it.
  prior_fallback: true
  prior_hamming_slack: 8
  prior_slack_on_failure_only: true
  # prior_region_matching: the restricted attempts match only the points the prior's images see
  # (faster at city scale, slower on noisy streams: docs/LOCALIZER.md "Pose priors").
  prior_region_matching: false
  stream_radius_m: 20
  stream_radius_growth_m_per_s: 10
  stream_max_radius_m: 500

models:
  # A repository laid out <repository>/<name>/<version>/model.cpfm. Each name serves its latest
  # version: the largest number (1 < 2 < 10), or the last name in lexicographic order for
  # non-numeric versions (e.g. dates). To roll out a new version, add its folder and send SIGHUP.
  repository: /var/lib/cpfloc/models    # example
  # And / or explicit files. A name must not be both in the repository and in the list.
  list:                                 # example
    - name: castle
      path: /var/lib/cpfloc/extra/castle.cpfm
      version: "2024-05-01"             # a label reported in responses; default "1"
