# The actors reach the learner over https, trust the CA and present the client certificate.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gait-actor
spec:
  template:
    spec:
      containers:
        - name: actor
          env:
            - name: GAIT_LEARNER
              value: https://gait-learner:50051
            - name: GAIT_CA_CERT
              value: /etc/gait-rl/tls/client/ca.crt
            - name: GAIT_CLIENT_CERT
              value: /etc/gait-rl/tls/client/client.crt
            - name: GAIT_CLIENT_KEY
              value: /etc/gait-rl/tls/client/client.key
          volumeMounts:
            - name: tls-client
              mountPath: /etc/gait-rl/tls/client
              readOnly: true
      volumes:
        - name: tls-client
          secret:
            secretName: gait-rl-tls-client
            defaultMode: 0400
