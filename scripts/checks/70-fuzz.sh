#!/usr/bin/env bash
# The fuzz targets (fuzz/, its own workspace, so checks 10 and 20 do not see it): formatting, then
# scripts/fuzz.sh builds them with the fuzzing instrumentation (the fuzz package through
# clippy-driver with -D warnings: its clippy check, see fuzz/rustc-wrapper.sh) and runs each for a
# few seconds over its committed seeds. Nothing tracked is written: new inputs go to
# fuzz/corpus-run/, crashes to fuzz/artifacts/, the build to fuzz/target/ (all ignored).
# lane: own-target
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo fmt --manifest-path fuzz/Cargo.toml --check
bash scripts/fuzz.sh "${FUZZ_CHECK_SECONDS:-3}"
