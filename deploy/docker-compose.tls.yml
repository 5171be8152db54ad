# TLS end to end for deploy/docker-compose.yml, mutual: the learner requires a client
# certificate signed by the local CA of every caller (actors, the health check, gait status and
# eval from the host). The one switch:
#   deploy/make-certs.sh                         # deploy/certs/: CA, learner and client certificates
#   docker-compose -f deploy/docker-compose.yml -f deploy/docker-compose.tls.yml -p gait-rl up -d
#   gait status --learner https://127.0.0.1:50051 --token-file token --ca-cert deploy/certs/ca.crt \
#     --client-cert deploy/certs/client.crt --client-key deploy/certs/client.key
# GAIT_CERTS names another directory of certificates (the files of deploy/make-certs.sh).
services:
  learner:
    environment:
      GAIT_TLS_CERT: /etc/gait-rl/tls/server.crt
      GAIT_TLS_KEY: /etc/gait-rl/tls/server.key
      GAIT_TLS_CLIENT_CA: /etc/gait-rl/tls/ca.crt
      # The health check's (gait status) trust and client certificate.
      GAIT_CA_CERT: /etc/gait-rl/tls/ca.crt
      GAIT_CLIENT_CERT: /etc/gait-rl/tls/client.crt
      GAIT_CLIENT_KEY: /etc/gait-rl/tls/client.key
    volumes:
      - ${GAIT_CERTS:-./certs}:/etc/gait-rl/tls:ro
    healthcheck:
      # The certificate names localhost, not 127.0.0.1's container alias.
      test: ["CMD", "gait", "status", "--learner", "https://localhost:50051", "--health"]

  actor:
    environment:
      GAIT_LEARNER: https://learner:50051
      GAIT_CA_CERT: /etc/gait-rl/tls/ca.crt
      GAIT_CLIENT_CERT: /etc/gait-rl/tls/client.crt
      GAIT_CLIENT_KEY: /etc/gait-rl/tls/client.key
    volumes:
      - ${GAIT_CERTS:-./certs}:/etc/gait-rl/tls:ro
