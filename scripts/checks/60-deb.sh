#!/usr/bin/env bash
# The Debian package: builds it from the debug binary check 20 left (scripts/build-deb.sh dev with
# PROPSONAR_BIN),
# installs it with dpkg -i (no systemd needed), checks its files, runs the unit's ExecStart for a
# few seconds with the default config (it must start its loopback links and exit 0 on SIGTERM),
# then removes and purges the package. Idempotent; writes only under target/.
set -euo pipefail
cd "$(dirname "$0")/../.."
# How long the service runs before SIGTERM (s): enough to bind its links and send heartbeats.
RUN_S=3

if ! command -v dpkg >/dev/null 2>&1; then
    echo "60-deb: no dpkg on this machine, skipped"
    exit 0
fi
# The binary 20-cargo-test built (and 40-peers ran): no second build with other features.
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
cargo test --workspace --no-run --quiet
deb=$(PROPSONAR_BIN="$target_dir/debug/propsonar" bash scripts/build-deb.sh dev | tail -n 1)

cleanup() { dpkg -r propsonar >/dev/null 2>&1 || true; dpkg -P propsonar >/dev/null 2>&1 || true; }
trap cleanup EXIT
cleanup
dpkg -i "$deb" >/dev/null

for f in /usr/bin/propsonar /etc/propsonar/propsonar.toml /usr/share/man/man1/propsonar.1.gz \
         /usr/share/man/man1/propsonar-run.1.gz /usr/share/bash-completion/completions/propsonar; do
    [ -e "$f" ] || { echo "60-deb: $f not installed" >&2; exit 1; }
done
unit=$(dpkg -L propsonar | grep -E '/systemd/system/propsonar\.service$' | head -n 1)
[ -n "$unit" ] || { echo "60-deb: no propsonar.service in the package" >&2; exit 1; }
grep -qx /etc/propsonar/propsonar.toml /var/lib/dpkg/info/propsonar.conffiles \
    || { echo "60-deb: the config is not a conffile" >&2; exit 1; }
/usr/bin/propsonar --version

# The unit's ExecStart, as systemd would run it (no shell: word-split only).
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
log=$(mktemp)
trap 'rm -f "$log"; cleanup' EXIT
status=0
NO_COLOR=1 timeout --preserve-status -s TERM "$RUN_S" $exec_start 2>"$log" || status=$?
if [ "$status" -ne 0 ] || ! grep -q terminated "$log" || ! grep -q 'udp-server:127.0.0.1' "$log"; then
    echo "60-deb: '$exec_start' did not start and stop cleanly (exit $status):" >&2
    cat "$log" >&2
    exit 1
fi
echo "60-deb: $(basename "$deb") installed, ExecStart ran ${RUN_S} s and stopped on SIGTERM, removed"
