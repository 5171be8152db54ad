# gait-rl on one workstation: a learner and any number of actors (README, "Run with
# docker-compose"):
#   deploy/build_images.sh
#   docker-compose -f deploy/docker-compose.yml -p gait-rl up -d --scale actor=3
#   gait eval --learner http://127.0.0.1:50051 --token gait-rl-local
# Variables (all optional): GAIT_CONFIG (a config of configs/, without .toml; default the torque
# walk), GAIT_TOKEN, GAIT_PORT / GAIT_METRICS_PORT (host ports), GAIT_ENVS (per actor),
# GAIT_LEARNER_IMAGE / GAIT_ACTOR_IMAGE (defaults: deploy/images.env).
services:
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
      GAIT_TOKEN: ${GAIT_TOKEN:-gait-rl-local}
      RUST_LOG: ${RUST_LOG:-info}
    volumes:
      - runs:/runs
    ports:
      - "${GAIT_PORT:-50051}:50051"
      - "${GAIT_METRICS_PORT:-9090}:9090"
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
      GAIT_TOKEN: ${GAIT_TOKEN:-gait-rl-local}
      GAIT_ENVS: ${GAIT_ENVS:-0}
      RUST_LOG: ${RUST_LOG:-info}
    depends_on:
      - learner
    restart: unless-stopped
    stop_grace_period: 20s

volumes:
  runs:
