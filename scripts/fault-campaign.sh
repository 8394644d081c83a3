#!/usr/bin/env bash
# The fault campaign: 1000 randomized short runs of the virtual-clock SITL world (both autopilot
# flavours; stalls, outliers, forged/spoofed sensors, link drops, mode changes, aborts, gusts, an
# impostor autopilot), each checked against "never commanded inside the minimum distance, never
# truly inside it". Writes docs/results/fault-campaign.md; exit 1 if any run broke the invariant.
#   scripts/fault-campaign.sh [--runs N] [--seed S]      (PROFILE=dev to skip the release build)
set -euo pipefail
cd "$(dirname "$0")/.."
profile="${PROFILE:-release}"
start=$(date +%s)
cargo run --quiet --profile "$profile" -p propsonar-sitl --example fault_campaign -- \
    --out docs/results/fault-campaign.md "$@"
echo "fault-campaign: $(( $(date +%s) - start )) s (build included), report in docs/results/fault-campaign.md"
