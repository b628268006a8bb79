#!/usr/bin/env bash
# Prints the router's Zenoh access control for a fleet, to paste into (or
# merge with) the router's config, e.g. deploy/zenoh/tls-router.json5:
#
#   deploy/security/make-acl.sh FLEET ID... > acl.json5
#
# Every party is matched by the common name of its certificate
# (make-certs.sh: CN = the id). Default deny; then:
#   - everyone may subscribe, query, reply and use liveliness in the fleet,
#     and the router delivers every publication;
#   - robot <id> may publish only its own pose/<id>, telemetry/<id>,
#     robot/<id>/cmd and robot/<id>/state, and coord/assignment (any UGV may
#     be elected; fencing, not access control, orders their assignments);
#   - only "mission" may publish goal, obstacles and estop.
# IDs are the robot ids; "mission" is added if not given.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 FLEET ID..." >&2
  exit 2
fi
fleet=$1; shift
p="flockmesh/v3/$fleet"
ids=()
for id in "$@"; do [ "$id" = mission ] || ids+=("$id"); done

echo "{"
echo "  access_control: {"
echo "    enabled: true,"
echo "    default_permission: \"deny\","
echo "    rules: ["
echo "      { id: \"read\", permission: \"allow\", flows: [\"ingress\", \"egress\"],"
echo "        messages: [\"declare_subscriber\", \"declare_queryable\", \"query\", \"reply\","
echo "                   \"liveliness_token\", \"declare_liveliness_subscriber\", \"liveliness_query\"],"
echo "        key_exprs: [\"$p/**\"] },"
echo "      { id: \"deliver\", permission: \"allow\", flows: [\"egress\"], messages: [\"put\", \"delete\"],"
echo "        key_exprs: [\"$p/**\"] },"
echo "      { id: \"mission\", permission: \"allow\", flows: [\"ingress\"], messages: [\"put\"],"
echo "        key_exprs: [\"$p/goal\", \"$p/obstacles\", \"$p/estop\"] },"
for id in "${ids[@]}"; do
  echo "      { id: \"own-$id\", permission: \"allow\", flows: [\"ingress\"], messages: [\"put\"],"
  echo "        key_exprs: [\"$p/pose/$id\", \"$p/telemetry/$id\", \"$p/robot/$id/cmd\","
  echo "                    \"$p/robot/$id/state\", \"$p/coord/assignment\"] },"
done
echo "    ],"
echo "    subjects: ["
echo "      { id: \"anyone\" },"
echo "      { id: \"mission\", cert_common_names: [\"mission\"] },"
for id in "${ids[@]}"; do
  echo "      { id: \"$id\", cert_common_names: [\"$id\"] },"
done
echo "    ],"
echo "    policies: ["
echo "      { rules: [\"read\", \"deliver\"], subjects: [\"anyone\"] },"
echo "      { rules: [\"mission\"], subjects: [\"mission\"] },"
for id in "${ids[@]}"; do
  echo "      { rules: [\"own-$id\"], subjects: [\"$id\"] },"
done
echo "    ],"
echo "  },"
echo "}"
