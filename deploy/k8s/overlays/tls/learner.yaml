# The learner speaks TLS with its certificate and requires client certificates of the CA
# (gait-learner reads GAIT_TLS_*); its probes' gait status trusts the CA and presents the client
# certificate (GAIT_CA_CERT, GAIT_CLIENT_*).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gait-learner
spec:
  template:
    spec:
      containers:
        - name: learner
          env:
            - name: GAIT_TLS_CERT
              value: /etc/gait-rl/tls/server/server.crt
            - name: GAIT_TLS_KEY
              value: /etc/gait-rl/tls/server/server.key
            - name: GAIT_TLS_CLIENT_CA
              value: /etc/gait-rl/tls/server/ca.crt
            - name: GAIT_CA_CERT
              value: /etc/gait-rl/tls/client/ca.crt
            - name: GAIT_CLIENT_CERT
              value: /etc/gait-rl/tls/client/client.crt
            - name: GAIT_CLIENT_KEY
              value: /etc/gait-rl/tls/client/client.key
          volumeMounts:
            - name: tls-server
              mountPath: /etc/gait-rl/tls/server
              readOnly: true
            - name: tls-client
              mountPath: /etc/gait-rl/tls/client
              readOnly: true
      volumes:
        - name: tls-server
          secret:
            secretName: gait-rl-tls-server
            defaultMode: 0400
        - name: tls-client
          secret:
            secretName: gait-rl-tls-client
            defaultMode: 0400
