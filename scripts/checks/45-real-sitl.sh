#!/usr/bin/env bash
# The real autopilots end to end (scripts/real-sitl.sh): ArduCopter and PX4 SIH SITL from
# ARDUPILOT_DIR / PX4_DIR (default ../shared/sitl beside the repo) flying the short square
# (examples/missions/sitl-square.toml) with `propsonar sitl --sensor-only` and `propsonar mission`
# (PX4 on the simulator's truth as external vision, tests/real_sitl/mocap.py), checked against
# issue #13's limits (tests/real_sitl/report.py --strict). Where a SITL is absent it is skipped,
# saying so; where pymavlink is missing the whole tier is. About 2 minutes per autopilot: the
# SITLs run in real time, one after the other. Runs the propsonar binary `cargo test --workspace`
# built (as 40-peers does: nothing compiles after 20-cargo-test). Writes only under
# target/real-sitl/.
# CI flies ArduCopter only (REAL_SITL_FLAVOURS defaults to "ardupilot" here): PX4 SIH is not green
# yet (docs/results/real-sitl.md: it holds the square without the plausibility test tripping, but
# its hover jitters at about 2 cm/s on SIH's hard-coded IMU noise, the simulated sensor's reading
# sits 3-6 mm under the truth at that speed, and the steady-state error is 5.3-7 mm against 5).
# REAL_SITL_FLAVOURS="ardupilot px4" flies both.
set -euo pipefail
export REAL_SITL_FLAVOURS="${REAL_SITL_FLAVOURS:-ardupilot}"
cd "$(dirname "$0")/../.."
if ! python3 -c "import pymavlink" 2>/dev/null; then
    echo "45-real-sitl: skip: pymavlink is not installed (scripts/install-deps.sh --rest installs it)"
    exit 0
fi
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
cargo test --workspace --no-run --quiet
export PROPSONAR_BIN="$target_dir/debug/propsonar"
test -x "$PROPSONAR_BIN" || { echo "45-real-sitl: $PROPSONAR_BIN was not built by cargo test" >&2; exit 1; }
bash scripts/real-sitl.sh
