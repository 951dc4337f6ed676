#!/usr/bin/env bash
# Makes a throwaway PKI and token keys for tests and trials (openssl):
#   scripts/make-test-certs.sh DIR
# DIR/ca.pem, ca.key           a test CA (1 day)
# DIR/server.pem, server.key   the server: DNS localhost, IP 127.0.0.1
# DIR/CLIENT.pem, CLIENT.key   client certificates, subject OU = role:
#                              vehicle (CN car-1), mapper (CN rig-1), admin (CN ops-1),
#                              norole (no OU), and intruder (OU admin, signed by other-ca)
# DIR/token.secret             an HS256 secret (32 random bytes, hex)
# DIR/token-rsa.key / .pub     an RSA key pair for RS256 tokens
# Never use these outside tests: the keys are unencrypted and short-lived.
set -euo pipefail
DIR=${1:?usage: scripts/make-test-certs.sh DIR}
mkdir -p "$DIR"
cd "$DIR"
days=1
q() { "$@" > /dev/null 2>&1 || { echo "make-test-certs: failed: $*" >&2; "$@"; exit 1; }; }
q openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days $days -subj "/O=Cairn test/CN=Cairn test CA"
q openssl req -x509 -newkey rsa:2048 -nodes -keyout other-ca.key -out other-ca.pem -days $days \
  -subj "/O=Elsewhere/CN=Another CA"
sign() {  # sign NAME SUBJECT CA [SAN]
  local name=$1 subject=$2 ca=$3 san=${4:-}
  q openssl req -newkey rsa:2048 -nodes -keyout "$name.key" -out "$name.csr" -subj "$subject"
  if [ -n "$san" ]; then
    printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth,clientAuth\n' "$san" > "$name.ext"
  else
    printf 'extendedKeyUsage=clientAuth\n' > "$name.ext"
  fi
  q openssl x509 -req -in "$name.csr" -CA "$ca.pem" -CAkey "$ca.key" -CAcreateserial -out "$name.pem" -days $days \
    -extfile "$name.ext"
  rm -f "$name.csr" "$name.ext"
}
sign server "/O=Cairn test/CN=localhost" ca "DNS:localhost,IP:127.0.0.1"
sign vehicle "/O=Cairn test/OU=vehicle/CN=car-1" ca
sign mapper "/O=Cairn test/OU=mapper/CN=rig-1" ca
sign admin "/O=Cairn test/OU=admin/CN=ops-1" ca
sign norole "/O=Cairn test/CN=nobody" ca
# A client certificate from a CA the server does not trust.
sign intruder "/O=Elsewhere/OU=admin/CN=intruder" other-ca
openssl rand -hex 32 > token.secret
q openssl genrsa -out token-rsa.key 2048
q openssl rsa -in token-rsa.key -pubout -out token-rsa.pub
chmod 600 ./*.key token.secret
echo "make-test-certs: CA, server and client certificates, token keys in $DIR"
