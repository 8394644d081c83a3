#!/usr/bin/env bash
# The one test command (README, .ci/run): installs what is missing, then runs every check in
# scripts/checks/ in name order. Any failing check fails the whole run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
# The checks build from scratch on CI: incremental state is only written, never reused, there.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
bash scripts/install-deps.sh
tree_state() { git status --porcelain 2>/dev/null; git diff 2>/dev/null | sha256sum; }
before="$(tree_state)"
start=$SECONDS
for check in scripts/checks/*.sh; do
    echo "=== $(basename "$check") ==="
    t0=$SECONDS
    bash "$check"
    echo "=== $(basename "$check") ok ($((SECONDS - t0)) s) ==="
done
# No check may rewrite a tracked file or leave an untracked one behind (outputs go to ignored dirs).
if [ "$(tree_state)" != "$before" ]; then
    echo "test.sh: the checks changed the tree (a tracked file rewritten or an untracked file left):" >&2
    git status --porcelain >&2
    exit 1
fi
echo "all checks passed in $((SECONDS - start)) s"
