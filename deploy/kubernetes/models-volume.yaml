# The model repository, <name>/<version>/model.cpfm, on a volume every replica mounts read-only
# (ReadOnlyMany: NFS, CephFS, a cloud file store). A deploy job writes a new version folder into
# it (docs/DEPLOY.md); the servers never write to it.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cpfloc-models
  labels: {app.kubernetes.io/name: cpfloc}
spec:
  accessModes: [ReadOnlyMany]
  resources:
    requests:
      storage: 20Gi
