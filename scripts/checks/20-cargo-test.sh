#!/usr/bin/env bash
# Every Rust unit, integration and doc test of the host workspace.
# deps: host
set -euo pipefail
cargo test --workspace --quiet
