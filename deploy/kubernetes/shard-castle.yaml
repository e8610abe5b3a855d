# Shard "castle": replicas serving the castle map (deploy/haproxy/models.map routes it here).
# A shard is a Deployment mounting only its models' folders of the repository, read-only; the
# headless Service lists its ready pods for HAProxy (DNS, server-template), so that HAProxy, not
# kube-proxy, balances each gRPC call (a ClusterIP Service would pin a client's HTTP/2
# connection to one pod). Sizing: docs/DEPLOY.md "Sizing a replica".
apiVersion: apps/v1
kind: Deployment
metadata:
  name: cpfloc-castle
  labels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
  strategy:
    # A rollout never takes a ready replica away before its successor is ready (/readyz).
    type: RollingUpdate
    rollingUpdate: {maxSurge: 1, maxUnavailable: 0}
  template:
    metadata:
      labels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
    spec:
      # >= preStop pause (5 s) + shutdown_grace_seconds (20 s, server-config.yaml) + margin.
      terminationGracePeriodSeconds: 30
      # One replica per node where the cluster allows: a node failure takes at most one, and two
      # localizations on one node's cores cost ~10 % more CPU each (docs/BENCHMARKS.md
      # "Scale-out", run K).
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
      securityContext: {runAsNonRoot: true, runAsUser: 999, fsGroup: 999}
      containers:
        - name: cpfloc-server
          image: cpfloc-server:latest          # deploy/Dockerfile
          args: ["--config", "/etc/cpfloc/server.yaml"]
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          startupProbe:                        # models are opened and validated before serving
            httpGet: {path: /healthz, port: metrics}
            periodSeconds: 2
            failureThreshold: 150
          livenessProbe:
            httpGet: {path: /healthz, port: metrics}
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:                      # every model READY, not draining
            httpGet: {path: /readyz, port: metrics}
            periodSeconds: 2
            failureThreshold: 1
          lifecycle:
            # Removed from the Service's endpoints at once; HAProxy's DNS (hold valid 2 s) drops
            # the pod within this pause, before SIGTERM starts the drain.
            preStop:
              exec: {command: ["sleep", "5"]}
          resources:
            # Measured (docs/BENCHMARKS.md "Scale-out"): RSS = mapped model bytes + 27-45 MiB after
            # load; castle maps 1.5 MiB. A city tile of a few hundred MB: request = its file + 48Mi.
            # The limit adds retain_freed_memory_mb (256) and a reload's second mapping.
            requests: {cpu: "2", memory: 64Mi}
            limits: {memory: 352Mi}
          volumeMounts:
            - {name: config, mountPath: /etc/cpfloc, readOnly: true}
            - {name: models, mountPath: /models/castle, subPath: castle, readOnly: true}
      volumes:
        - name: config
          configMap: {name: cpfloc-server-config}
        - name: models
          persistentVolumeClaim: {claimName: cpfloc-models, readOnly: true}
---
apiVersion: v1
kind: Service
metadata:
  name: cpfloc-castle
  labels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
spec:
  clusterIP: None                              # headless: one DNS record per ready pod
  selector: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: cpfloc-castle
  labels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: cpfloc-castle}
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: cpfloc-castle
  labels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: cpfloc, cpfloc.io/shard: castle}
