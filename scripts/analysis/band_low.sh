#!/usr/bin/env bash
# Why channel/paper outreaches beam/paper with white props and the pink ambient source (the one
# beam-vs-channel exception of the reach table), and what raising the band's low edge costs
# elsewhere. Renders 3 s scenes with `propsonar simulate` (fixed seeds), estimates each with
# `band_low_hz` = 300 (default), 1000, 2000, 3000 Hz, and scores the share of estimates (after the
# first 20 frames) within 20 mm of the wall, averaged over the seeds.
# Writes docs/results/eval-band-low.md. Usage: scripts/analysis/band_low.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
BANDS=(300 1000 2000 3000)

# share SOURCE CONDITION DISTANCE METHOD EXTRACT SEEDS... -> mean share within 20 mm per band
share() {
    local src=$1 cond=$2 d=$3 method=$4 extract=$5; shift 5
    local cells=()
    for lo in "${BANDS[@]}"; do
        printf 'band_low_hz = %s\n' "$lo" >"$WORK/band.toml"
        local sum=0
        for seed in "$@"; do
            local wav="$WORK/$src-$cond-$d-$seed.wav"
            [ -f "$wav" ] || "$BIN" simulate --distance "$d" --duration 3 --source "$src" \
                --noise "$cond" --seed "$seed" --out "$wav" 2>/dev/null
            v=$("$BIN" estimate "$wav" --config "$WORK/band.toml" --method "$method" \
                --extract "$extract" | awk -F, -v d="$d" \
                'NR > 21 { n++; e = $2 - d; if (e < 0) e = -e; if (e <= 0.02) k++ } END { printf "%.4f", k / n }')
            sum=$(awk -v s="$sum" -v v="$v" 'BEGIN { print s + v }')
        done
        cells+=("$(awk -v s="$sum" -v n=$# 'BEGIN { printf "%.0f %%", 100 * s / n }')")
    done
    local IFS='|'
    echo "| $src | $cond | $d | $method/$extract |${cells[*]}|"
}

{
    echo "# Band low edge vs the ambient echo"
    echo
    echo "\`scripts/analysis/band_low.sh\`: share of estimates within 20 mm (after the first 20 frames)"
    echo "of 3 s scenes, mean over the seeds (white: 1-6, recorded: 1-3), for the estimator's band"
    echo "starting at 300 Hz (the default) to 3 kHz. See eval-findings.md, item 5."
    echo
    echo "| source | condition | distance m | config | 300 Hz | 1 kHz | 2 kHz | 3 kHz |"
    echo "|---|---|---|---|---|---|---|---|"
    for d in 0.5 0.7; do
        for cfg in beam/paper beam/tracked channel/paper channel/tracked; do
            share white ambient "$d" "${cfg%/*}" "${cfg#*/}" 1 2 3 4 5 6
        done
    done
    for spec in ambient:0.3 ambient-10:0.5 ambient-10:1.0 snr10:0.6 snr20:1.5 snr20:2.0; do
        share recorded "${spec%%:*}" "${spec##*:}" beam tracked 1 2 3
    done
} >docs/results/eval-band-low.md
cat docs/results/eval-band-low.md
