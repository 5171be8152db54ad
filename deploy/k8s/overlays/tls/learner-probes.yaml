# The base's gRPC probes (plaintext) replaced by `gait status --health` over TLS, with the
# same timing. localhost is among the names of the learner's certificate (make-certs.sh).
- op: replace
  path: /spec/template/spec/containers/0/readinessProbe
  value:
    exec:
      command: ["/usr/local/bin/gait", "status", "--learner", "https://localhost:50051", "--health"]
    periodSeconds: 10
    timeoutSeconds: 5
    failureThreshold: 3
- op: replace
  path: /spec/template/spec/containers/0/livenessProbe
  value:
    exec:
      command: ["/usr/local/bin/gait", "status", "--learner", "https://localhost:50051", "--health"]
    initialDelaySeconds: 60
    periodSeconds: 15
    timeoutSeconds: 5
    failureThreshold: 10
