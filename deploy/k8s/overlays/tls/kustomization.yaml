# The base with TLS end to end, mutual: the learner requires of every caller (actors, its own
# probes, gait status and eval) a client certificate signed by the local CA. The one switch:
#   deploy/make-certs.sh deploy/k8s/overlays/tls/certs   # the CA and the certificates (not in git)
#   kubectl apply -k deploy/k8s/overlays/tls
# From outside the cluster (kubectl port-forward svc/gait-learner 50051):
#   gait status --learner https://localhost:50051 --ca-cert deploy/k8s/overlays/tls/certs/ca.crt \
#     --client-cert deploy/k8s/overlays/tls/certs/client.crt \
#     --client-key deploy/k8s/overlays/tls/certs/client.key --token-file deploy/k8s/base/token
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

resources:
  - ../../base

# The learner's certificate and key (with the CA, for its own client check), and the client
# certificate every caller presents. Keys are secrets: certs/ stays out of git.
secretGenerator:
  - name: gait-rl-tls-server
    files:
      - certs/ca.crt
      - certs/server.crt
      - certs/server.key
  - name: gait-rl-tls-client
    files:
      - certs/ca.crt
      - certs/client.crt
      - certs/client.key

patches:
  - path: learner.yaml
  - path: actor.yaml
  # Kubernetes' gRPC probes speak plaintext only: with TLS the probes run `gait status --health`
  # in the container, over TLS with the client certificate.
  - path: learner-probes.yaml
    target:
      kind: Deployment
      name: gait-learner
