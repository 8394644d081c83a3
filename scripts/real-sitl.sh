#!/usr/bin/env bash
# Real autopilots end to end (tests/real_sitl): ArduCopter and PX4 (SIH) SITL binaries from
# ARDUPILOT_DIR / PX4_DIR (default ../shared/sitl beside the repo), `propsonar sitl --sensor-only`
# feeding the autopilot, `propsonar mission` flying examples/missions/sitl-square.toml, checked by
# tests/real_sitl/report.py against the limits of the issue. Skips, saying so, where a SITL is absent.
# `--record` writes docs/results/real-sitl.md (and its plots); otherwise the report goes to
# target/real-sitl/. REAL_SITL_FLAVOURS="ardupilot" flies one autopilot only.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out="$root/target/real-sitl"
report="$out/real-sitl.md"
[ "${1:-}" = --record ] && report="$root/docs/results/real-sitl.md"
bin="${PROPSONAR_BIN:-$root/target/debug/propsonar}"
[ -x "$bin" ] || cargo build --quiet -p propsonar
shared="$root/../shared/sitl"
mkdir -p "$out"
runs=()
# REAL_SITL_FLAVOURS picks the autopilots (default both).
for flavour in ${REAL_SITL_FLAVOURS:-ardupilot px4}; do
    case $flavour in
        ardupilot) dir="${ARDUPILOT_DIR:-$shared/ardupilot}"; exe="$dir/build/sitl/bin/arducopter" ;;
        px4) dir="${PX4_DIR:-$shared/px4}"; exe="$dir/build/px4_sitl_default/bin/px4" ;;
    esac
    if [ ! -x "$exe" ]; then
        echo "real-sitl: skip $flavour: $exe not found (set ${flavour^^}_DIR to a SITL build)"
        continue
    fi
    rm -rf "$out/$flavour"
    ARDUPILOT_DIR="${ARDUPILOT_DIR:-$shared/ardupilot}" PX4_DIR="${PX4_DIR:-$shared/px4}" \
        timeout 600 python3 tests/real_sitl/fly.py "$flavour" --out "$out/$flavour" --bin "$bin" \
        >"$out.$flavour.log" 2>&1 || { cat "$out.$flavour.log"; exit 1; }
    runs+=("$out/$flavour")
done
if [ ${#runs[@]} -eq 0 ]; then
    echo "real-sitl: no SITL present: skipped"
    exit 0
fi
mkdir -p "$(dirname "$report")"
python3 tests/real_sitl/report.py "${runs[@]}" --out "$report" --strict
