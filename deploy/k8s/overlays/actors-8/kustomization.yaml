# The base with 8 actors instead of 2: `kubectl apply -k deploy/k8s/overlays/actors-8`. Copy
# this directory for another actor count.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

resources:
  - ../../base

replicas:
  - name: gait-actor
    count: 8
