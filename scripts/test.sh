#!/usr/bin/env bash
# The one test command (README, .ci/run): installs what is missing, then runs every check in
# scripts/checks/. Any failing check fails the whole run.
#
# The checks run in two lanes at once, each in name order: the host workspace lane (10 fmt/clippy,
# 20 cargo test, then the checks that use what 20 built) and the second lane, of the checks that
# build in target dirs of their own and say so with a `# lane: own-target` line (30 no_std, 50
# firmware, which reuses 30's builds, the fuzz targets). A lone cargo build leaves one of the
# two cores idle through its serial stretches (one big crate, a link); two independent builds fill
# them. Each check's output goes to target/checks/<name>.log and is printed when it ends, so the
# lanes' logs do not interleave. `scripts/test.sh --serial` runs the checks one after another.
# What the host build needs is installed first; the rest (cross toolchain, QEMU, the Python peers)
# installs while checks marked `# deps: host` (fmt/clippy, cargo test) already run, and every other
# check waits for it.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
# The checks build from scratch on CI: incremental state is only written, never reused, there.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
bash scripts/install-deps.sh --host
tree_state() { git status --porcelain 2>/dev/null; git diff 2>/dev/null | sha256sum; }
before="$(tree_state)"
start=$SECONDS
logs=target/checks
mkdir -p "$logs"
rm -rf "$logs/install-deps.status" "$logs/.deps-reported"
# (an `if`, so that set -e cannot end the subshell before the status is written)
( if bash scripts/install-deps.sh --rest >"$logs/install-deps.log" 2>&1; then echo 0; else echo 1; fi \
      >"$logs/install-deps.status" ) &

# Waits for the background install (once per lane; its log is printed by the first lane to see it).
wait_deps() {
    until [ -s "$logs/install-deps.status" ]; do sleep 1; done
    if mkdir "$logs/.deps-reported" 2>/dev/null; then flush <"$logs/install-deps.log"; fi
    [ "$(cat "$logs/install-deps.status")" = 0 ] || { echo "test.sh: install-deps.sh --rest failed" >&2; return 1; }
}

host_checks=()
other_checks=()
for check in scripts/checks/*.sh; do
    if grep -qx '# lane: own-target' "$check"; then other_checks+=("$check"); else host_checks+=("$check"); fi
done

# Runs the given checks in order; stops at the first failure. Prints each check's log when it ends.
run_lane() {
    for check in "$@"; do
        local name log t0
        name="$(basename "$check" .sh)"
        log="$logs/$name.log"
        grep -qx '# deps: host' "$check" || wait_deps || return 1
        t0=$SECONDS
        if bash "$check" >"$log" 2>&1; then
            { echo "=== $name ==="; cat "$log"; echo "=== $name ok ($((SECONDS - t0)) s) ==="; } | flush
        else
            { echo "=== $name ==="; cat "$log"; echo "=== $name FAILED ($((SECONDS - t0)) s) ==="; } | flush
            return 1
        fi
    done
}
# One lane's report at a time (a lock around the print).
flush() { flock "$logs/.print" cat; }

status=0
if [ "${1:-}" = --serial ]; then
    run_lane "${host_checks[@]}" "${other_checks[@]}" || status=1
else
    run_lane "${other_checks[@]}" &
    other=$!
    run_lane "${host_checks[@]}" || status=1
    wait "$other" || status=1
fi
[ "$status" -eq 0 ] || { echo "test.sh: a check failed (its log is above and in $logs/)" >&2; exit 1; }

# No check may rewrite a tracked file or leave an untracked one behind (outputs go to ignored dirs).
if [ "$(tree_state)" != "$before" ]; then
    echo "test.sh: the checks changed the tree (a tracked file rewritten or an untracked file left):" >&2
    git status --porcelain >&2
    exit 1
fi
echo "all checks passed in $((SECONDS - start)) s"
