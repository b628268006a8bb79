#!/usr/bin/env bash
# CI's fuzz smoke run: builds the fuzz targets and runs each for a bounded
# number of inputs (libFuzzer's -runs, not wall-clock time) over its
# committed corpus, failing on any crash, timeout or memory blow-up.
#
# By default only the cheap targets (wire, keys: they need flockmesh-schemas
# alone); FUZZ_LOADERS=1 adds agent_config and scenario, whose crates link
# Zenoh and take many minutes to build instrumented. FUZZ_RUNS sets the
# inputs per target (default 20000).
#
# Installs what it lacks: the nightly toolchain (rustup, minimal profile)
# and cargo-fuzz (`cargo install --locked`, pinned, skipped when that
# version is installed, so a cached ~/.cargo keeps it).
set -euo pipefail
cd "$(dirname "$0")"

runs="${FUZZ_RUNS:-20000}"
cargo_fuzz_version="0.13.2"

if ! cargo +nightly --version >/dev/null 2>&1; then
  rustup toolchain install nightly --profile minimal
fi
cargo +nightly --version
if [ "$(cargo fuzz --version 2>/dev/null || true)" != "cargo-fuzz $cargo_fuzz_version" ]; then
  cargo install --locked cargo-fuzz --version "$cargo_fuzz_version"
fi
cargo fuzz --version
# cargo fuzz has no --locked: check the committed lock file is current first.
cargo +nightly fetch --locked --quiet

targets=(wire keys)
features=()
if [ "${FUZZ_LOADERS:-0}" = 1 ]; then
  targets+=(agent_config scenario)
  features=(--features loaders)
fi

# Debug assertions and overflow checks on, as in the test builds.
cargo +nightly fuzz build --debug-assertions "${features[@]}"

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
for t in "${targets[@]}"; do
  echo "fuzz smoke: $t, $runs runs over corpus/$t"
  mkdir -p "$scratch/$t"
  # New inputs go to the scratch folder (the first one), so the committed
  # corpus stays as it is; a crash is written to artifacts/$t/.
  log="$scratch/$t.log"
  if ! cargo +nightly fuzz run --debug-assertions "${features[@]}" "$t" "$scratch/$t" "corpus/$t" -- \
    -runs="$runs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 >"$log" 2>&1; then
    tail -n 80 "$log"
    echo "fuzz smoke: $t failed (the input is in fuzz/artifacts/$t/)" >&2
    exit 1
  fi
  grep -E '^(Done|stat::number_of_executed_units|stat::peak_rss_mb)' "$log"
done
echo "fuzz smoke: ${targets[*]} passed"
