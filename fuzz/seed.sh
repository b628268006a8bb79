#!/usr/bin/env bash
# Seeds the fuzz targets from the repository's own inputs: the golden wire
# vectors (schemas/tests/wire/golden.rs), one key per topic, the agent
# configs (deploy/agents/, agent/examples/) and the scenario files
# (scenarios/). Writes into DIR/<target>/ (default: fuzz/work), from where
# `cargo fuzz run <target> DIR/<target>` grows a corpus and `cargo fuzz
# cmin` shrinks it into fuzz/corpus/<target>/ (see README.md).
set -euo pipefail
fuzz="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$fuzz")"
out="${1:-$fuzz/work}"
mkdir -p "$out"/{wire,keys,agent_config,scenario}

# wire: the dispatch byte (the type's index in fuzz_targets/wire.rs's
# TYPES), then a golden vector of that type.
types=(Pose RobotState RobotCmd Goal Obstacles Assignment Estop Telemetry SimClock)
awk '/^ *"[A-Z][A-Za-z\/]*",$/ { gsub(/[ ",]/, ""); name = $0; next }
     name != "" && /^ *"[0-9a-f]+",$/ { gsub(/[ ",]/, ""); print name, $0; name = "" }' \
  "$root/schemas/tests/wire/golden.rs" |
  while read -r case hex; do
    for i in "${!types[@]}"; do
      if [ "${case%%/*}" = "${types[$i]}" ]; then
        { printf "\\x$(printf %02x "$i")"; printf '%s' "$hex" | xxd -r -p; } \
          >"$out/wire/golden-${case//\//-}"
      fi
    done
  done
[ "$(ls "$out/wire" | wc -l)" -ge "${#types[@]}" ] || {
  echo "seed.sh: found fewer golden vectors than message types in golden.rs" >&2
  exit 1
}

# keys: one concrete key per topic.
n=0
for rest in pose/uav-1 pose/-3/12/uav-1 robot/ugv-1/state robot/ugv-1/cmd goal \
  obstacles obstacle/pillar coord/candidate/ugv-1 coord/assignment estop \
  telemetry/uav-2 sim/clock alive/uav-3; do
  printf '%s' "flockmesh/v3/lund/$rest" >"$out/keys/key-$n"
  n=$((n + 1))
done

cp "$root"/deploy/agents/*.toml "$root"/agent/examples/*.toml "$out/agent_config/"
cp "$root"/scenarios/*.toml "$out/scenario/"
echo "seeded $out: $(ls "$out/wire" | wc -l) wire, $n keys," \
  "$(ls "$out/agent_config" | wc -l) agent configs, $(ls "$out/scenario" | wc -l) scenarios"
