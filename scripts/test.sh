#!/usr/bin/env bash
# The one test command (README, .ci/run): installs what is missing, then runs every check in
# scripts/checks/ in name order. Any failing check fails the whole run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
bash scripts/install-deps.sh
start=$SECONDS
for check in scripts/checks/*.sh; do
    echo "=== $(basename "$check") ==="
    t0=$SECONDS
    bash "$check"
    echo "=== $(basename "$check") ok ($((SECONDS - t0)) s) ==="
done
echo "all checks passed in $((SECONDS - start)) s"
