# The rollout actors: stateless, everything else (scenario, networks, exploration, seeds) comes
# from the learner at registration. Scale with `kubectl scale deployment gait-actor
# --replicas=N` or an overlay (overlays/actors-8). Each actor names itself after its pod.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gait-actor
  labels:
    app.kubernetes.io/name: gait-actor
    app.kubernetes.io/component: actor
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: gait-actor
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gait-actor
        app.kubernetes.io/component: actor
    spec:
      # SIGTERM stops an actor cleanly (exit 0).
      terminationGracePeriodSeconds: 20
      containers:
        - name: actor
          image: gait-rl/actor:0.1.0
          imagePullPolicy: IfNotPresent
          # No args: gait-actor reads its flags from these variables (clap `env`).
          env:
            - name: GAIT_LEARNER
              value: http://gait-learner:50051
            # 0: the learner's default (experiment.envs_per_actor).
            - name: GAIT_ENVS
              value: "0"
            - name: GAIT_TOKEN
              valueFrom:
                secretKeyRef:
                  name: gait-rl-token
                  key: token
            - name: RUST_LOG
              value: info
          # No probes: an actor serves nothing. A stuck actor is visible in the learner's
          # status (`gait status`), and an actor that loses the learner reconnects with backoff
          # by itself.
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              memory: 1Gi
