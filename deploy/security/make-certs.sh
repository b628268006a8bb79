#!/usr/bin/env bash
# Makes a fleet CA and one certificate per party, for mutual TLS:
#
#   deploy/security/make-certs.sh OUT_DIR GROUND_HOST ID...
#
# OUT_DIR/ca.pem, ca.key          the fleet CA (keep ca.key offline)
# OUT_DIR/ground.pem, ground.key  the ground station's router: CN "ground",
#                                 subjectAltName GROUND_HOST, localhost, 127.0.0.1
# OUT_DIR/<id>.pem, <id>.key      one per robot id (its agent) and for
#                                 "mission" (the mission station), "mocap"
#                                 (the motion-capture bridge) and any
#                                 other party (e.g. "observer"): CN = the
#                                 name, which access control matches
# OUT_DIR/<id>.bridge.pem, .key   one per robot id other than "mission"
#                                 and "mocap":
#                                 its bridge (the robot driver), CN
#                                 "<id>.bridge", the only party that may
#                                 publish robot/<id>/state
#
# Every party's certificate also names localhost and 127.0.0.1, so a bridge
# can check the agent it reaches over loopback. The names that access
# control matches (flockmesh-coordinator acl) are the CNs.
#
# ECDSA P-256 keys in PKCS#8, SHA-256 signatures, valid 825 days. Needs
# openssl. Existing files are never overwritten.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 OUT_DIR GROUND_HOST ID... (robot ids, 'mission', 'mocap', other parties)" >&2
  exit 2
fi
out=$1; host=$2; shift 2
command -v openssl >/dev/null || { echo "$0: needs openssl" >&2; exit 1; }
mkdir -p "$out"
umask 077
for id in "$@"; do
  if ! [[ "$id" =~ ^[A-Za-z0-9_-]{1,64}$ ]]; then
    echo "$0: id '$id' is not a Flockmesh id ([A-Za-z0-9_-], at most 64)" >&2
    exit 2
  fi
done

key() { [ -e "$1" ] || openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

if [ ! -e "$out/ca.pem" ]; then
  key "$out/ca.key"
  openssl req -x509 -new -key "$out/ca.key" -sha256 -days 825 -subj "/CN=flockmesh fleet CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$out/ca.pem"
fi

# sign NAME CN EXT...: a certificate for NAME signed by the CA.
sign() {
  local name=$1 cn=$2; shift 2
  [ -e "$out/$name.pem" ] && return 0
  key "$out/$name.key"
  local ext; ext=$(mktemp)
  printf '%s\n' "basicConstraints=critical,CA:FALSE" "keyUsage=critical,digitalSignature" "$@" > "$ext"
  openssl req -new -key "$out/$name.key" -subj "/CN=$cn" -out "$out/$name.csr"
  openssl x509 -req -in "$out/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial \
    -days 825 -sha256 -extfile "$ext" -out "$out/$name.pem" 2>/dev/null
  rm -f "$ext" "$out/$name.csr"
}

sign ground ground "extendedKeyUsage=serverAuth,clientAuth" \
  "subjectAltName=DNS:$host,DNS:localhost,IP:127.0.0.1"
made=()
for id in "$@"; do
  sign "$id" "$id" "extendedKeyUsage=clientAuth,serverAuth" \
    "subjectAltName=DNS:$id,DNS:localhost,IP:127.0.0.1"
  made+=("$id")
  if [ "$id" != mission ] && [ "$id" != mocap ]; then
    sign "$id.bridge" "$id.bridge" "extendedKeyUsage=clientAuth,serverAuth" \
      "subjectAltName=DNS:localhost,IP:127.0.0.1"
    made+=("$id.bridge")
  fi
done
echo "certificates in $out: ca.pem, ground.pem/key, $(printf '%s.pem/key ' "${made[@]}")"
