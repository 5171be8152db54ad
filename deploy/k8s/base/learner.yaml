# The learner: trains the experiment, serves gait.v1.Learner (gRPC) to the actors and
# Prometheus metrics, and keeps its run (checkpoints, metrics.csv) on the gait-rl-runs volume.
# The same command starts the run and, after a crash or a rescheduled pod, resumes it from its
# newest checkpoint. Reaching the budget ends the process with exit 0; a Deployment restarts
# it all the same, and the resumed, finished run exits again at once (the pod then shows
# CrashLoopBackOff): once a run is over, scale this Deployment to 0 or delete the kustomization.
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: gait-rl-runs
  labels:
    app.kubernetes.io/name: gait-learner
    app.kubernetes.io/component: learner
spec:
  # One learner writes it; ReadWriteOnce is enough and every storage class offers it.
  accessModes:
    - ReadWriteOnce
  resources:
    requests:
      storage: 10Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gait-learner
  labels:
    app.kubernetes.io/name: gait-learner
    app.kubernetes.io/component: learner
spec:
  replicas: 1
  # Recreate, not RollingUpdate: the old learner stops (and writes its final checkpoint) before
  # the new one starts, so two learners never share one run directory or one volume.
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: gait-learner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gait-learner
        app.kubernetes.io/component: learner
    spec:
      # SIGTERM writes a final checkpoint before the process exits.
      terminationGracePeriodSeconds: 60
      containers:
        - name: learner
          image: gait-rl/learner:0.1.0
          imagePullPolicy: IfNotPresent
          # The image's entrypoint is gait-learner; the config comes from the ConfigMap.
          args:
            - /etc/gait-rl/experiment/walk_torque_ppo.toml
            - --run-dir
            - /runs/walk_torque_ppo
            - --listen
            - 0.0.0.0:50051
            - --metrics-listen
            - 0.0.0.0:9090
          env:
            - name: GAIT_TOKEN
              valueFrom:
                secretKeyRef:
                  name: gait-rl-token
                  key: token
            - name: RUST_LOG
              value: info
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9090
          # grpc.health.v1 of gait.v1.Learner (no token needed): SERVING while the run trains,
          # NOT_SERVING once it is over. Native gRPC probes need Kubernetes 1.24 or later.
          readinessProbe:
            grpc:
              port: 50051
              service: gait.v1.Learner
            periodSeconds: 10
            failureThreshold: 3
          # Generous: the learner loads libtorch and may resume a large checkpoint before it
          # serves (up to 60 s + 10 × 15 s).
          livenessProbe:
            grpc:
              port: 50051
              service: gait.v1.Learner
            initialDelaySeconds: 60
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 10
          # CPU training by default; for `device = "cuda"` on a GPU node add
          # `nvidia.com/gpu: 1` to the limits.
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: experiment
              mountPath: /etc/gait-rl/experiment
              readOnly: true
            - name: runs
              mountPath: /runs
      volumes:
        - name: experiment
          configMap:
            name: gait-rl-experiment
        - name: runs
          persistentVolumeClaim:
            claimName: gait-rl-runs
---
# The learner's address for the actors (http://gait-learner:50051) and for Prometheus.
apiVersion: v1
kind: Service
metadata:
  name: gait-learner
  labels:
    app.kubernetes.io/name: gait-learner
    app.kubernetes.io/component: learner
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9090"
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: gait-learner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
