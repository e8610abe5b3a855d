# A hardened cpfloc-server (docs/SECURITY.md): TLS on the public listener, a bearer token on
# every call, the admin plane on a 0600 Unix socket only, ModelAdmin paths confined to the
# repository, limits, a token for the metrics, no reflection.
#   cpfloc-server --config /etc/cpfloc/server-hardened.yaml
# Paths are examples; deploy/cpfloc-server.service runs it sandboxed as the user cpfloc.

# Vehicles and phones connect here, over TLS.
listen: 0.0.0.0:50051
tls:
  cert_file: /etc/cpfloc/tls/server.pem
  key_file: /etc/cpfloc/tls/server.key
  # Uncomment for mutual TLS (clients present certificates signed by these roots); with it,
  # auth.tls_subjects can give a certificate a role without a token.
  # client_ca_file: /etc/cpfloc/tls/clients-ca.pem

# ModelAdmin (load / unload / reload) is served here only: a Unix socket of mode 0600 in the
# service's private runtime directory. On the public port ModelAdmin is UNIMPLEMENTED.
#   sudo -u cpfloc cpfloc-client models --admin unix:/run/cpfloc/admin.sock --token-file ops.token
admin:
  listen: unix:/run/cpfloc/admin.sock
  # LoadModel / ReloadModel paths must resolve inside these folders (default: the repository).
  allowed_roots: [/var/lib/cpfloc/models]

auth:
  # NAME ROLE sha256:HEX lines (roles localize, admin, metrics); re-read on SIGHUP.
  # Make one: TOKEN=$(openssl rand -hex 32); printf %s "$TOKEN" | sha256sum
  tokens_file: /etc/cpfloc/tokens
  # tls_subjects:                        # with tls.client_ca_file
  #   - {subject: "CN=fleet-gateway,O=Example Corp", role: localize}
  # One client (token / certificate / IP) may have this many requests queued or running.
  max_in_flight_per_client: 8

# gRPC server reflection off: the API is published as the .proto instead.
reflection: false

# Prometheus on loopback, and a token all the same (role metrics).
metrics_listen: 127.0.0.1:9464
metrics:
  token_file: /etc/cpfloc/metrics-tokens

workers: 4
queue_limit: 64
shutdown_grace_seconds: 10
drain_timeout_seconds: 30

limits:
  max_features_per_request: 20000
  max_image_dimension: 20000
  max_message_bytes: 16777216
  # Models hosted at once, bytes of model files mapped at once (a reload counts both versions),
  # failed config models listed.
  max_models: 16
  max_mapped_bytes: 17179869184   # 16 GiB
  max_failed_models: 8

localizer:
  preset: dubrovnik
  verify_checksums: true

models:
  repository: /var/lib/cpfloc/models
