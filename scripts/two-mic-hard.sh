#!/usr/bin/env bash
# Two mics in the hard room without the ambient source, at hover (issue 16): the default
# estimator against adaptive averaging (`adaptive_csd_frames = 64`), on recorded propellers.
# Runs `propsonar eval --only distance,step --conditions hard-no-ambient --sources recorded`
# with and without `--config` (adaptive), draws the delay-time heatmap of a 0.3 m hover with
# each, and writes docs/results/two-mic-hard.md (+ two-mic-hard-heatmap-*.png).
# Usage: scripts/two-mic-hard.sh [THREADS]
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS="${1:-2}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
# The release binary in $BIN, a scratch $WORK removed on exit.
source scripts/analysis/common.sh
OUT=docs/results
LONG=64
echo "adaptive_csd_frames = $LONG" > "$WORK/adaptive.toml"
EVAL=(eval --only distance,step --conditions hard-no-ambient --sources recorded --threads "$THREADS")
"$BIN" "${EVAL[@]}" --out "$WORK/default" 2>/dev/null
"$BIN" "${EVAL[@]}" --config "$WORK/adaptive.toml" --out "$WORK/adaptive" 2>/dev/null

"$BIN" simulate --distance 0.3 --duration 6 --source recorded --noise hard-no-ambient --seed 16 \
    --out "$WORK/hover.wav" 2>/dev/null
"$BIN" estimate "$WORK/hover.wav" --plot "$OUT/two-mic-hard-heatmap-default.png" >/dev/null
"$BIN" estimate "$WORK/hover.wav" --config "$WORK/adaptive.toml" \
    --plot "$OUT/two-mic-hard-heatmap-adaptive.png" >/dev/null

reach() { grep ",$2," "$1/eval-reach.csv" | cut -d, -f4; }
share() { # dir config distance -> percent within 20 mm
    awk -F, -v c="$2" -v d="$3" '$4 == c && $3 + 0 == d + 0 { printf "%.0f", $8 * 100 }' "$1/eval-distance.csv"
}
step() { # dir condition config -> "median / worst"
    grep "| recorded / $2 | $3 |" "$1/eval-report-distance-step.md" | awk -F'|' '{ gsub(/ /, "", $4); gsub(/ /, "", $5); print $4 " / " $5 }'
}
{
    echo "# Two mics, hard room without the ambient source, at hover"
    echo
    echo "\`scripts/two-mic-hard.sh\`: \`propsonar eval --only distance,step --conditions hard-no-ambient"
    echo "--sources recorded\` with the default estimator and with adaptive averaging"
    echo "(\`--config\` with \`adaptive_csd_frames = $LONG\`: a ${LONG}-frame exponential average, 2.97 s, reports"
    echo "while the wall is still and restarts from the default 6-frame one when that one confirms another"
    echo "lag; \`dsp/src/adaptive.rs\`). Condition \`hard-no-ambient\`: 0 dB pink self-noise, floor 1 m"
    echo "below, soft wall 0.7, 1 dB mic mismatch. Each scene is 4 s, scored after 1.5 s (so the long"
    echo "average holds 32 to 86 frames while scored). Target (issue 16): reach >= 0.5 m, step <= 0.5 s."
    echo
    echo "| config | default reach (m) | adaptive reach (m) |"
    echo "|---|---|---|"
    for c in beam/tracked beam/paper channel/tracked channel/paper; do
        echo "| $c | $(reach "$WORK/default" "$c") | $(reach "$WORK/adaptive" "$c") |"
    done
    echo
    echo "Share of estimates within 20 mm, beam/tracked:"
    echo
    echo "| distance (m) | default | adaptive |"
    echo "|---|---|---|"
    for d in 0.04 0.05 0.075 0.1 0.15 0.2 0.25 0.3 0.4 0.5 0.6 0.7 0.8 1.0; do
        echo "| $d | $(share "$WORK/default" beam/tracked "$d") % | $(share "$WORK/adaptive" beam/tracked "$d") % |"
    done
    echo
    echo "Step 0.3 -> 0.8 m (5 seeds), settle median / worst (s):"
    echo
    echo "| condition | config | default | adaptive |"
    echo "|---|---|---|---|"
    for cond in snr20 hard; do
        for c in beam/tracked channel/tracked; do
            echo "| $cond | $c | $(step "$WORK/default" "$cond" "$c") | $(step "$WORK/adaptive" "$cond" "$c") |"
        done
    done
    echo
    echo "What it shows. The long average turns 0.04-0.3 m from mostly wrong into 100 % within 20 mm"
    echo "(0.15 m: 87 %), and 0.6-0.7 m to 80-87 %, but 0.4-0.5 m and beyond 0.8 m still fail, so the"
    echo "formal reach only moves from 0.05 to 0.10 m and the 0.5 m target is not met. Measured with"
    echo "\`propsonar simulate\` + \`estimate\` on 8 s files: each impairment alone (0 dB pink self-noise with"
    echo "the floor, the soft wall or the mismatch) is >= 88 % within 20 mm at 0.5 m with a 64-frame"
    echo "average, all together 14 %: the remaining errors are stable wrong peaks (near 0.07, 0.10 and"
    echo "0.23 m), not noise that more averaging removes. The step cost is one or two frames (0.44 ->"
    echo "0.48 s worst at snr20 for beam/tracked; channel/tracked was already over 0.5 s). The"
    echo "multi-frequency CW idea (harmonic phases) was not tried."
    echo
    echo "Delay-time heatmaps of a 0.3 m hover (recorded props, hard-no-ambient, seed 16), beam/tracked:"
    echo "default \`two-mic-hard-heatmap-default.png\`, adaptive \`two-mic-hard-heatmap-adaptive.png\`."
    echo
    echo "![default](two-mic-hard-heatmap-default.png)"
    echo
    echo "![adaptive](two-mic-hard-heatmap-adaptive.png)"
} > "$OUT/two-mic-hard.md"
cat "$OUT/two-mic-hard.md"
