# gait-rl on one workstation: a learner and any number of actors (README, "Run with
# docker-compose"):
#   deploy/build_images.sh
#   docker-compose -f deploy/docker-compose.yml -p gait-rl up -d --scale actor=3
#   docker cp "$(docker-compose -f deploy/docker-compose.yml -p gait-rl ps -q learner)":/run/gait-rl/secrets/token - | tar -xO > token
#   gait eval --learner http://127.0.0.1:50051 --token-file token
# The token: GAIT_TOKEN when it is set; otherwise the `token` service writes a random one to the
# `secrets` volume at the first start (`gait token`: kept across restarts, never printed), which
# the learner and actors read (GAIT_TOKEN_FILE). There is no default token.
# TLS (mutual, every client presents a certificate), the one switch: deploy/make-certs.sh, then
# add `-f deploy/docker-compose.tls.yml` (see that file).
# Variables (all optional): GAIT_CONFIG (a config of configs/, without .toml; default the torque
# walk), GAIT_TOKEN, GAIT_PORT / GAIT_METRICS_PORT (host ports), GAIT_BIND (the host address the
# ports are published on: 127.0.0.1, this machine only, unless set, e.g. to 0.0.0.0 for actors
# on other machines), GAIT_ENVS (per actor), GAIT_LEARNER_IMAGE / GAIT_ACTOR_IMAGE (defaults:
# deploy/images.env).
services:
  # Writes the token file once (the learner image holds the gait CLI), then exits.
  token:
    image: ${GAIT_LEARNER_IMAGE:-gait-rl/learner:0.1.0}
    entrypoint: ["/usr/local/bin/gait"]
    command: ["token", "/run/gait-rl/secrets/token"]
    volumes:
      - secrets:/run/gait-rl/secrets
    restart: "no"

  learner:
    image: ${GAIT_LEARNER_IMAGE:-gait-rl/learner:0.1.0}
    # The same command starts the run and, after a crash or `docker-compose restart`, resumes
    # it from its newest checkpoint on the `runs` volume.
    command:
      - /etc/gait-rl/configs/${GAIT_CONFIG:-walk_torque_ppo}.toml
      - --run-dir
      - /runs/${GAIT_CONFIG:-walk_torque_ppo}
      - --listen
      - 0.0.0.0:50051
      - --metrics-listen
      - 0.0.0.0:9090
    environment:
      # Empty unless set: the learner then reads GAIT_TOKEN_FILE.
      GAIT_TOKEN: ${GAIT_TOKEN:-}
      GAIT_TOKEN_FILE: /run/gait-rl/secrets/token
      RUST_LOG: ${RUST_LOG:-info}
    volumes:
      - runs:/runs
      - secrets:/run/gait-rl/secrets:ro
    ports:
      - "${GAIT_BIND:-127.0.0.1}:${GAIT_PORT:-50051}:50051"
      - "${GAIT_BIND:-127.0.0.1}:${GAIT_METRICS_PORT:-9090}:9090"
    depends_on:
      token:
        condition: service_completed_successfully
    healthcheck:
      # grpc.health.v1 of gait.v1.Learner: SERVING while the run trains.
      test: ["CMD", "gait", "status", "--learner", "http://127.0.0.1:50051", "--health"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 60s
    # A crash restarts it; reaching the budget (exit 0) ends the run for good.
    restart: on-failure
    # SIGTERM writes a final checkpoint first.
    stop_grace_period: 60s

  actor:
    image: ${GAIT_ACTOR_IMAGE:-gait-rl/actor:0.1.0}
    # Stateless: everything else comes from the learner at registration. An actor that loses
    # the learner reconnects with backoff by itself.
    environment:
      GAIT_LEARNER: http://learner:50051
      GAIT_TOKEN: ${GAIT_TOKEN:-}
      GAIT_TOKEN_FILE: /run/gait-rl/secrets/token
      GAIT_ENVS: ${GAIT_ENVS:-0}
      RUST_LOG: ${RUST_LOG:-info}
    volumes:
      - secrets:/run/gait-rl/secrets:ro
    depends_on:
      token:
        condition: service_completed_successfully
      learner:
        condition: service_started
    restart: unless-stopped
    stop_grace_period: 20s

volumes:
  runs:
  secrets:
