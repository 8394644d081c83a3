#!/usr/bin/env bash
# Formatting and lints for the host workspace and the firmware workspace.
# deps: host
set -euo pipefail
cargo fmt --all --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
