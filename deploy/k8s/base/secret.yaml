# The bearer token that the learner requires of actors and clients (GAIT_TOKEN in both).
# REPLACE `change-me` before applying: edit it here, or create the Secret yourself
#   kubectl create secret generic gait-rl-token --from-literal=token=$(openssl rand -hex 16)
# and remove secret.yaml from kustomization.yaml's resources (otherwise `kubectl apply -k`
# sets the token back to change-me).
apiVersion: v1
kind: Secret
metadata:
  name: gait-rl-token
type: Opaque
stringData:
  token: change-me
