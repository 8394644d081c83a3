#!/usr/bin/env bash
# Speed of `propsonar estimate` (issue 3 part 5, issue 16): whole process over a 60 s two-mic file
# at N = 2048 (beam and channel methods) and over a 60 s 4-channel file with the 35 mm square
# array (examples/geometry/square-35mm.toml, the array estimator with its defaults), pinned to
# one core, best and median of RUNS runs. CPU time (user + sys) is the one-core cost; wall time
# is shown too (it includes waiting when the machine is shared).
# Writes docs/results/bench-estimate.md. Usage: scripts/bench-estimate.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS="${1:-7}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
# The release binary in $BIN, a scratch $WORK removed on exit.
source scripts/analysis/common.sh
DURATION_S=60
"$BIN" simulate --distance 0.8 --duration "$DURATION_S" --source recorded --noise snr20 \
    --out "$WORK/bench.wav" 2>/dev/null
ARRAY_GEOMETRY=examples/geometry/square-35mm.toml
"$BIN" simulate --distance 0.5 --wall-azimuth 20 --duration "$DURATION_S" --source recorded \
    --noise snr20 --geometry "$ARRAY_GEOMETRY" --out "$WORK/bench4.wav" 2>/dev/null
PIN=""
command -v taskset >/dev/null 2>&1 && PIN="taskset -c 0"
# One table row: LABEL then the estimate arguments, timed RUNS times.
bench_row() {
    local label="$1"; shift
    local cpu=() wall=()
    for _ in $(seq "$RUNS"); do
        # /usr/bin/time is not always installed: use bash's TIMEFORMAT (real user sys).
        t=$( { TIMEFORMAT='%R %U %S'; time $PIN "$BIN" estimate "$@" >/dev/null 2>"$WORK/err"; } 2>&1 )
        read -r real user sys <<<"$t"
        cpu+=("$(awk -v u="$user" -v s="$sys" 'BEGIN { print u + s }')"); wall+=("$real")
    done
    best_cpu=$(printf '%s\n' "${cpu[@]}" | sort -g | head -1)
    med_cpu=$(printf '%s\n' "${cpu[@]}" | sort -g | sed -n "$(( (RUNS + 1) / 2 ))p")
    best_wall=$(printf '%s\n' "${wall[@]}" | sort -g | head -1)
    # x real time: whole numbers from 10x, two decimals below.
    local fmt='BEGIN { x = d / c; printf (x >= 10 ? "%.0fx" : "%.2fx"), x }'
    x_best=$(awk -v d="$DURATION_S" -v c="$best_cpu" "$fmt")
    x_med=$(awk -v d="$DURATION_S" -v c="$med_cpu" "$fmt")
    printf '| %s | %.3f | %.3f | %s | %s | %.3f |' "$label" "$best_cpu" "$med_cpu" "$x_best" "$x_med" "$best_wall"
}
results=()
for method in beam channel; do
    results+=("$(bench_row "$method" "$WORK/bench.wav" --method "$method")")
done
array_row="$(bench_row "array, 4 mics" "$WORK/bench4.wav" --geometry "$ARRAY_GEOMETRY")"
{
    echo "# propsonar estimate speed"
    echo
    echo "\`scripts/bench-estimate.sh $RUNS\`: whole process (\`propsonar estimate FILE > /dev/null\`: read WAV,"
    echo "estimate every 2048-sample frame, write CSV) over a ${DURATION_S} s 2-channel 16-bit 44.1 kHz file"
    echo "(recorded props, snr20), pinned to one core ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)),"
    echo "release build, $RUNS runs. Target: >= 500x real time."
    echo
    echo "| method | best CPU s | median CPU s | x real time (best) | x real time (median) | best wall s |"
    echo "|---|---|---|---|---|---|"
    printf '%s\n' "${results[@]}"
    echo
    echo 'The 4-mic path: `propsonar estimate FILE --geometry '"$ARRAY_GEOMETRY"'` over a '"${DURATION_S}"' s'
    echo "4-channel 16-bit 44.1 kHz file (the 35 mm square, recorded props, snr20, the wall 0.5 m away"
    echo "turned 20 deg right), the array estimator with its defaults (N = 2048, fan +-60 x +-30 deg in 15 deg"
    echo "steps, null-steering form, ambient null, the fast scan of dsp/src/array/projected.rs; one estimate"
    echo "per frame). Target (issue 16): >= 300x."
    echo
    echo "| path | best CPU s | median CPU s | x real time (best) | x real time (median) | best wall s |"
    echo "|---|---|---|---|---|---|"
    echo "$array_row"
    echo
    echo "Load average while measuring: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores."
} > docs/results/bench-estimate.md
cat docs/results/bench-estimate.md
