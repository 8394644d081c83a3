#!/usr/bin/env bash
# The real autopilots end to end (scripts/real-sitl.sh): ArduCopter and PX4 SIH SITL from
# ARDUPILOT_DIR / PX4_DIR (default ../shared/sitl beside the repo) flying the short square
# (examples/missions/sitl-square.toml) with `propsonar sitl --sensor-only` and `propsonar mission`,
# checked against issue #13's limits (tests/real_sitl/report.py --strict). Where a SITL is absent
# it is skipped, saying so. A few minutes: both SITLs run in real time, one after the other.
# Runs the propsonar binary `cargo test --workspace` built (as 40-peers does: nothing compiles).
# Meant to become scripts/checks/45-real-sitl.sh (host lane, after 20-cargo-test and 40-peers)
# once both autopilots are green: today PX4 SIH is not (docs/results/real-sitl.md), so
# REAL_SITL_FLAVOURS=ardupilot runs ArduCopter alone.
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
cargo test --workspace --no-run --quiet
export PROPSONAR_BIN="$target_dir/debug/propsonar"
test -x "$PROPSONAR_BIN" || { echo "real-sitl-ci: $PROPSONAR_BIN was not built by cargo test" >&2; exit 1; }
bash scripts/real-sitl.sh
