# The gRPC proxy: HAProxy routing by x-cpfloc-model to the shards (deploy/haproxy/haproxy.cfg,
# docs/DEPLOY.md). Clients connect to the Service cpfloc-proxy:50051.
apiVersion: v1
kind: ConfigMap
metadata:
  name: cpfloc-haproxy
  labels: {app.kubernetes.io/name: cpfloc-proxy}
data:
  haproxy.cfg: |
    # deploy/haproxy/haproxy.cfg for Kubernetes: the same global, defaults, frontend and shard
    # defaults (deploy_tests.manifests checks they are identical), the replicas found through each shard's
    # headless Service (server-template: up to 20 pods per shard, re-resolved every 2 s).
    global
        # Buffers of 1 MB: a whole Localize request (~0.8-1 MB) fits in one, so it crosses the proxy
        # in one piece. With the default 16 KB buffers every request took ~50 buffer cycles and the
        # proxy added 4-5 ms to a round trip; with 1 MB buffers and one thread, 0.44-0.70 ms
        # (pure transport, docs/BENCHMARKS.md "Scale-out"). Memory: up to 2 buffers per call in flight, at most
        # tune.buffers.limit buffers (1 GiB) in all; calls beyond wait for a free buffer.
        tune.bufsize 1048576
        tune.buffers.limit 1024
        maxconn 1024
        # One thread: on a small proxy, handing a stream between threads cost more than it saved
        # (and made the latency jumpy). Scale the proxy out instead, or raise it on a big host.
        nbthread "${CPFLOC_PROXY_THREADS-1}"
        # The gRPC replies of the proxy itself (unknown model, no metadata).
        lua-load "${CPFLOC_PROXY_DIR-/etc/haproxy/cpfloc}/grpc_status.lua"
        log stderr format raw local0 "${CPFLOC_PROXY_LOG_LEVEL-notice}"
        # The runtime API (show servers state, set server ... state maint): for scripts, not a network.
        stats socket "${CPFLOC_PROXY_ADMIN_SOCKET-/tmp/cpfloc-haproxy.sock}" mode 600 level admin
        # cpfloc requests are ~1 MB: a larger HTTP/2 window than the 64 KB default lets a client send
        # one without waiting for WINDOW_UPDATEs (the server's own window is 8 MB, transport.h).
        tune.h2.initial-window-size 1048576

    resolvers kubernetes
        parse-resolv-conf
        hold valid 2s
        hold obsolete 2s
        accepted_payload_size 8192

    defaults
        mode http
        log global
        option httplog
        # Only failed calls are logged (at "err", above the notice filter of the log line).
        option dontlog-normal
        option log-separate-errors
        timeout connect 1s
        # Inactivity limits; a LocalizeStream is idle between frames, a unary call while it computes.
        timeout client 120s
        timeout server 120s
        timeout queue 10s
        timeout check 1s

    frontend grpc
        bind "${CPFLOC_PROXY_LISTEN-:50051}" proto h2
        # No routing metadata: a gRPC INVALID_ARGUMENT from the proxy (grpc_status.lua: a
        # Trailers-Only response once the request is read), never a guess at a shard.
        acl routed req.fhdr(x-cpfloc-model) -m found
        http-request set-var(txn.grpc_status) int(3) unless routed
        http-request set-var-fmt(txn.grpc_message) "the call has no x-cpfloc-model metadata; the proxy routes by it (send the request's model)" unless routed
        http-request use-service lua.grpc_status unless routed
        # model -> shard backend (models.map; an absolute path: HAProxy opens it after parsing).
        use_backend "%[req.fhdr(x-cpfloc-model),map(${CPFLOC_PROXY_DIR-/etc/haproxy/cpfloc}/models.map,unknown_model)]"
        default_backend unknown_model

    # A model no shard serves: gRPC NOT_FOUND, from the proxy.
    backend unknown_model
        http-request set-var(txn.grpc_status) int(5)
        http-request set-var-fmt(txn.grpc_message) "no shard serves model '%[req.fhdr(x-cpfloc-model),bytes(0,128),url_enc]' (x-cpfloc-model)"
        http-request use-service lua.grpc_status

    # What every shard does: balance, health, retries.
    defaults shard
        mode http
        log global
        option httplog
        option dontlog-normal
        option log-separate-errors
        timeout connect 1s
        timeout client 120s
        timeout server 120s
        timeout queue 10s
        timeout check 1s
        balance leastconn
        option httpchk
        http-check send meth GET uri /readyz
        http-check expect status 200
        retries 3
        option redispatch 1
        retry-on conn-failure
        # init-addr: a replica whose name does not resolve yet starts DOWN instead of failing the start.
        # Each server line adds `check-proto h1 port METRICS`: /readyz is HTTP/1 on the metrics port
        # (HAProxy 2.6 does not take check-proto from default-server: the checks would speak h2).
        default-server proto h2 check inter 500ms fastinter 250ms fall 2 rise 2 init-addr last,libc,none

    backend shard_castle from shard
        server-template castle- 20 cpfloc-castle.cpfloc.svc.cluster.local:50051 check-proto h1 port 9464 resolvers kubernetes init-addr none

    backend shard_fountain_south from shard
        server-template fountain-south- 20 cpfloc-fountain-south.cpfloc.svc.cluster.local:50051 check-proto h1 port 9464 resolvers kubernetes init-addr none
  models.map: |
    # x-cpfloc-model -> the backend (shard) whose replicas serve it (deploy/haproxy/haproxy.cfg).
    # One line per model; a model absent here is answered NOT_FOUND by the proxy itself. Keep it in
    # step with the shards' repositories (docs/DEPLOY.md "Cutting a city into shards").
    castle          shard_castle
    fountain        shard_fountain_south
    south_building  shard_fountain_south
  grpc_status.lua: |
    -- A gRPC status answered by HAProxy itself (deploy/haproxy/haproxy.cfg): the unknown-model and
    -- missing-metadata replies. `http-request return` cannot serve them: it answers before the ~1 MB
    -- request has been read and then resets the stream, which gRPC clients report as CANCELLED
    -- instead of the status. This service first reads the request — the whole body of a unary call,
    -- the first message of a stream (whose client waits for an answer before it sends more) — then
    -- sends a Trailers-Only response: HTTP 200, content-type application/grpc, grpc-status and
    -- grpc-message in the headers, no body.
    --   http-request set-var(txn.grpc_status) int(5)
    --   http-request set-var-fmt(txn.grpc_message) "..."   (percent-encoded, as gRPC expects)
    --   http-request use-service lua.grpc_status

    local function read_exactly(applet, count)
      while count > 0 do
        local chunk = applet:receive(math.min(count, 65536))
        if chunk == nil or chunk == "" then return false end
        count = count - #chunk
      end
      return true
    end

    core.register_service("grpc_status", "http", function(applet)
      local streaming = applet.path:sub(-6) == "Stream"
      -- gRPC message framing: 1 byte compressed flag, 4 bytes big-endian length, the message.
      local prefix = applet:receive(5)
      if prefix ~= nil and #prefix == 5 then
        local length = string.unpack(">I4", prefix, 2)
        read_exactly(applet, length)
      end
      if not streaming then
        repeat local rest = applet:receive(65536) until rest == nil or rest == ""
      end
      applet:set_status(200)
      applet:add_header("content-type", "application/grpc")
      applet:add_header("content-length", "0")
      applet:add_header("grpc-status", tostring(applet:get_var("txn.grpc_status")))
      applet:add_header("grpc-message", applet:get_var("txn.grpc_message") or "")
      applet:start_response()
    end)
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: cpfloc-proxy
  labels: {app.kubernetes.io/name: cpfloc-proxy}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: cpfloc-proxy}
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxSurge: 1, maxUnavailable: 0}
  template:
    metadata:
      labels: {app.kubernetes.io/name: cpfloc-proxy}
    spec:
      terminationGracePeriodSeconds: 30
      containers:
        - name: haproxy
          image: haproxy:2.6                 # the Debian 12 package's version, as tested
          args: ["-W", "-db", "-f", "/usr/local/etc/haproxy/haproxy.cfg"]
          env:
            - {name: CPFLOC_PROXY_LISTEN, value: ":50051"}
            - {name: CPFLOC_PROXY_DIR, value: /usr/local/etc/haproxy}
            # Keep freed 1 MB buffers (deploy/haproxy/haproxy.cfg): 3-4 ms of proxy CPU per call otherwise.
            - {name: MALLOC_TRIM_THRESHOLD_, value: "268435456"}
            - {name: MALLOC_MMAP_THRESHOLD_, value: "33554432"}
          ports:
            - {name: grpc, containerPort: 50051}
          readinessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 2
          livenessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 10
          resources:
            # One thread (nbthread 1); buffers of 1 MB, at most tune.buffers.limit (1024) of them.
            requests: {cpu: "1", memory: 256Mi}
            limits: {memory: 1280Mi}
          volumeMounts:
            - {name: config, mountPath: /usr/local/etc/haproxy, readOnly: true}
      volumes:
        - name: config
          configMap: {name: cpfloc-haproxy}
---
# What clients connect to. A client's HTTP/2 connection stays on one proxy pod; the proxies
# spread each call over the replicas.
apiVersion: v1
kind: Service
metadata:
  name: cpfloc-proxy
  labels: {app.kubernetes.io/name: cpfloc-proxy}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: cpfloc-proxy}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: cpfloc-proxy
  labels: {app.kubernetes.io/name: cpfloc-proxy}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: cpfloc-proxy}
