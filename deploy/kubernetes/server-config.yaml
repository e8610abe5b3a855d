# The cpfloc-server configuration of every shard (configs/server.yaml documents each key). A
# shard's Deployment mounts only its models under /models, so the same file serves them all.
# deploy_tests.manifests parses it with the server's own parser (unknown keys fail).
apiVersion: v1
kind: ConfigMap
metadata:
  name: cpfloc-server-config
  labels: {app.kubernetes.io/name: cpfloc}
data:
  server.yaml: |
    listen: 0.0.0.0:50051
    # /metrics, /healthz (liveness) and /readyz (readiness): the kubelet and HAProxy probe here.
    metrics_listen: 0.0.0.0:9464
    # One query keeps one core busy: workers = the CPU request of the pod.
    workers: 2
    queue_limit: 16
    # SIGTERM: requests in flight get this long; terminationGracePeriodSeconds covers it plus
    # the preStop pause (deploy_tests.manifests checks it).
    shutdown_grace_seconds: 20
    drain_timeout_seconds: 30
    listener_stall_seconds: 10
    retain_freed_memory_mb: 256
    reflection: true
    limits:
      max_models: 64
      max_failed_models: 16
      max_features_per_request: 20000
      max_message_bytes: 16777216
    localizer:
      preset: dubrovnik
      verify_checksums: true
    models:
      repository: /models
