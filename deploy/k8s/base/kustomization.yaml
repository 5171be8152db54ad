# gait-rl on Kubernetes: one learner (Deployment + Service + a volume for runs) and a Deployment
# of actors, the experiment config as a ConfigMap, the token as a generated Secret. Apply with
#   gait token deploy/k8s/base/token                # once: a random token (or, without gait:
#                                                   # (umask 077; openssl rand -hex 32 > deploy/k8s/base/token))
#   kubectl apply -k deploy/k8s/base                # 2 actors
#   kubectl apply -k deploy/k8s/overlays/actors-8   # the same with 8 actors
#   kubectl apply -k deploy/k8s/overlays/tls        # with TLS end to end (see that overlay)
# The images are those of deploy/images.env (deploy/build_images.sh builds them; load them into
# the cluster's nodes, e.g. `kind load docker-image`, or push them to a registry the cluster
# pulls from). tests/tests/deploy_manifests.rs keeps these files in step with the binaries,
# docker-compose.yml and the Dockerfiles.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

labels:
  - pairs:
      app.kubernetes.io/part-of: gait-rl
    # Selectors stay as written (they are immutable once applied); pods get the label.
    includeSelectors: false
    includeTemplates: true

resources:
  - learner.yaml
  - actor.yaml

# The experiment the learner trains, mounted at /etc/gait-rl/experiment. kustomize reads only
# files inside this directory, so walk_torque_ppo.toml is a copy of configs/walk_torque_ppo.toml
# (the test checks that they are identical). The generated name carries a content hash, so an
# edit rolls the learner; note that a run directory that already holds a run resumes with the
# config it started with: a changed experiment needs a new --run-dir.
configMapGenerator:
  - name: gait-rl-experiment
    files:
      - walk_torque_ppo.toml

# The bearer token that the learner requires of actors and clients (GAIT_TOKEN in both), from
# the file `token` beside this one (not in git: .gitignore). There is no placeholder: without
# the file, `kubectl apply -k` stops with an error naming it, and `kubectl apply -k` never sets
# a token back. The generated name carries a content hash, so a new token rolls the pods.
secretGenerator:
  - name: gait-rl-token
    files:
      - token
