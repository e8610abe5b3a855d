# kubectl apply -k deploy/kubernetes   (docs/DEPLOY.md). Shards, proxy and config of one city.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: cpfloc
resources:
  - namespace.yaml
  - server-config.yaml
  - models-volume.yaml
  - shard-castle.yaml
  - shard-fountain-south.yaml
  - proxy.yaml
