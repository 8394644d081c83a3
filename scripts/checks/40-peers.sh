#!/usr/bin/env bash
# Peer tests (tests/peers/test_*.py, pytest) against real MAVLink implementations (pymavlink,
# MAVProxy). Runs the propsonar binary and mav-dialect's frames example as `cargo test --workspace`
# builds them (test profile, opt-level 2, the same feature set): after 20-cargo-test this compiles
# nothing, where a separate `cargo build` (other features) or a release build would compile the
# whole workspace again. Exports PROPSONAR_BIN and PROPSONAR_DIALECT_FRAMES.
# test_listen.py runs `propsonar listen -` against pymavlink; test_web_view.py loads the web view in
# headless Chromium (skipped, saying so, only where /usr/bin/chromium is missing).
# pytest exit code 5 (no tests collected) fails the check too.
set -euo pipefail
cd "$(dirname "$0")/../.."
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
cargo test --workspace --no-run --quiet
export PROPSONAR_BIN="$target_dir/debug/propsonar"
export PROPSONAR_DIALECT_FRAMES="$target_dir/debug/examples/frames"
for exe in "$PROPSONAR_BIN" "$PROPSONAR_DIALECT_FRAMES"; do
    test -x "$exe" || { echo "40-peers: $exe was not built by cargo test" >&2; exit 1; }
done
export PROPSONAR_REPO="$PWD"
python3 -m pytest -q -p no:cacheprovider tests/peers
