#!/usr/bin/env bash
# A small PKI for a daf fleet (openssl CLI): one CA, then one certificate per name, each
# valid for `localhost`, 127.0.0.1 and the name itself, usable as TLS server and client.
#   deploy/make-certs.sh DIR                         # router agent-b1 agent-b2 consumer
#   deploy/make-certs.sh DIR agent-b7 agent-b8       # more names, same CA (kept if present)
# Writes DIR/ca.pem (+ ca.key), DIR/NAME.pem, DIR/NAME.key; keys are mode 600 (daf refuses
# a key open to group/others). The common name is the identity the router's access control
# matches (`cert_common_names` in deploy/zenohd-fleet.json5): agents are `agent-{bridge id}`.
# For production use your own CA; this is for tests and a first deployment.
set -euo pipefail
dir=${1:?usage: make-certs.sh DIR [NAME...]}
shift
if [ "$#" -eq 0 ]; then set -- router agent-b1 agent-b2 consumer; fi
umask 077
mkdir -p "$dir"
cd "$dir"
ec=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)
if [ ! -f ca.pem ]; then
  openssl req -x509 "${ec[@]}" -days 825 -subj "/CN=daf fleet CA" \
    -keyout ca.key -out ca.pem \
    -addext "basicConstraints=critical,CA:TRUE" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
fi
for name in "$@"; do
  openssl req "${ec[@]}" -subj "/CN=$name" -keyout "$name.key" -out "$name.csr" 2>/dev/null
  printf '%s\n' "subjectAltName=DNS:localhost,IP:127.0.0.1,DNS:$name" \
    "basicConstraints=critical,CA:FALSE" "keyUsage=critical,digitalSignature" \
    "extendedKeyUsage=serverAuth,clientAuth" > "$name.ext"
  openssl x509 -req -in "$name.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 825 \
    -extfile "$name.ext" -out "$name.pem" 2>/dev/null
  rm -f "$name.csr" "$name.ext"
done
chmod 644 ./*.pem
chmod 600 ./*.key
