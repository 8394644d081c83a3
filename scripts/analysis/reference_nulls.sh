#!/usr/bin/env bash
# Renders the scenes of the reference-null experiment and runs scripts/analysis/reference_nulls.py
# and weightings.py (need python3-numpy); writes docs/results/eval-reference-nulls.md.
set -euo pipefail
source "$(dirname "$0")/common.sh"
args=()
for spec in "ambient recorded 1.0" "ambient white 0.5" "snr20 recorded 1.0" "snr20 recorded 2.0" \
            "snr10 recorded 0.6" "snr10 recorded 1.0" "snr0 recorded 0.3" "snr0 white 1.0" \
            "mismatch recorded 1.6" "floor recorded 1.2" "hard recorded 0.5" "hard recorded 1.0"; do
    read -r noise source d <<<"$spec"
    f="$WORK/${noise}-${source}-${d}.wav"
    "$BIN" simulate --distance "$d" --duration 4 --noise "$noise" --source "$source" --seed 5 \
        --out "$f" 2>/dev/null
    args+=("$f:$d")
done
{
    echo "# Reference-null experiment (ambient echo lock)"
    echo
    echo "\`scripts/analysis/reference_nulls.sh\`: 4 s scenes (seed 5), one 8-frame CSD window every"
    echo "4 frames after 20 frames; a window counts when the highest peak is within 3 samples of the"
    echo "true echo lag. See eval-findings.md for what it shows."
    echo
    python3 scripts/analysis/reference_nulls.py "${args[@]}"
    echo
    echo "## Bin weightings (same scenes, wall null, even part removed)"
    echo
    python3 scripts/analysis/weightings.py "${args[@]}"
} > docs/results/eval-reference-nulls.md
cat docs/results/eval-reference-nulls.md
