#!/usr/bin/env bash
# Every Rust unit, integration and doc test of the host workspace.
set -euo pipefail
cargo test --workspace --quiet
