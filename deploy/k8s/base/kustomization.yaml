# gait-rl on Kubernetes: one learner (Deployment + Service + a volume for runs) and a Deployment
# of actors, the experiment config as a ConfigMap. Apply with
#   kubectl apply -k deploy/k8s/base                # 2 actors
#   kubectl apply -k deploy/k8s/overlays/actors-8   # the same with 8 actors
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
  - secret.yaml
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
