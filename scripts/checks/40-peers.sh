#!/usr/bin/env bash
# Peer tests (tests/peers/test_*.py, pytest) against real MAVLink implementations (pymavlink,
# MAVProxy). Builds what they run, in one cargo invocation so shared crates compile once, and
# exports the paths: PROPSONAR_BIN (release propsonar), PROPSONAR_DIALECT_FRAMES (mav-dialect's
# frames example). pytest exit code 5 (no tests collected) fails the check too.
set -euo pipefail
cd "$(dirname "$0")/../.."
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --quiet --release -p propsonar --bin propsonar -p propsonar-dialect --example frames
export PROPSONAR_BIN="$target_dir/release/propsonar"
export PROPSONAR_DIALECT_FRAMES="$target_dir/release/examples/frames"
export PROPSONAR_REPO="$PWD"
python3 -m pytest -q -p no:cacheprovider tests/peers
