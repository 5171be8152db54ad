#!/usr/bin/env bash
# deploy/make-certs.sh [DIR]: the certificates of a TLS deployment of gait-rl, made with openssl
# (ECDSA P-256), valid GAIT_CERT_DAYS days (default 365):
#   DIR/ca.crt      a local certificate authority; every party trusts it (ca.key signs, keep it
#   DIR/ca.key      private; it is not mounted anywhere)
#   DIR/server.crt  the learner's certificate and key, for the names of GAIT_CERT_NAMES (default:
#   DIR/server.key  learner, gait-learner, localhost, 127.0.0.1: compose, Kubernetes, probes, host)
#   DIR/client.crt  a client certificate and key for mutual TLS (actors, probes, gait status and
#   DIR/client.key  gait eval), presented where the learner sets a client CA (--tls-client-ca)
# DIR defaults to deploy/certs (what deploy/docker-compose.tls.yml mounts); Kubernetes' TLS
# overlay reads deploy/k8s/overlays/tls/certs. A DIR that already holds a CA is left alone, so
# a second run renews nothing: remove DIR to make new certificates. Keys are readable by their
# owner only.
set -euo pipefail
dir="${1:-$(dirname "$0")/certs}"
days="${GAIT_CERT_DAYS:-365}"
names="${GAIT_CERT_NAMES:-learner gait-learner localhost 127.0.0.1}"
command -v openssl >/dev/null || { echo "make-certs: openssl not found" >&2; exit 1; }
if [ -e "$dir/ca.crt" ]; then
  echo "make-certs: $dir already holds a CA: kept (remove $dir to make new certificates)"
  exit 0
fi
mkdir -p "$dir"
umask 077
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
ec=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)

openssl req -x509 "${ec[@]}" -keyout "$dir/ca.key" -out "$dir/ca.crt" -days "$days" \
  -subj "/CN=gait-rl local CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  2>/dev/null

san=""
for name in $names; do
  if [[ "$name" =~ ^[0-9.]+$ || "$name" == *:* ]]; then san+="IP:$name,"; else san+="DNS:$name,"; fi
done
# sign NAME CN USAGE [SAN]: NAME.key and NAME.crt signed by the CA.
sign() {
  local name="$1" cn="$2" usage="$3" alt="${4:-}"
  openssl req "${ec[@]}" -keyout "$dir/$name.key" -out "$work/$name.csr" -subj "/CN=$cn" 2>/dev/null
  {
    echo "basicConstraints=critical,CA:FALSE"
    echo "keyUsage=critical,digitalSignature"
    echo "extendedKeyUsage=$usage"
    [ -n "$alt" ] && echo "subjectAltName=$alt"
  } > "$work/$name.ext"
  openssl x509 -req -in "$work/$name.csr" -CA "$dir/ca.crt" -CAkey "$dir/ca.key" \
    -CAcreateserial -CAserial "$work/ca.srl" -out "$dir/$name.crt" -days "$days" \
    -extfile "$work/$name.ext" 2>/dev/null
}
sign server gait-learner serverAuth "${san%,}"
sign client gait-rl-client clientAuth
chmod 644 "$dir"/*.crt
echo "make-certs: wrote $dir/{ca,server,client}.{crt,key} (server names: $names; $days days)"
