#!/usr/bin/env bash
# CI cost of `propsonar listen` and the web view: wall time of compiling the cpal stack (cpal,
# alsa, alsa-sys, dasp_sample) on top of propsonar-audio, and propsonar-web (+ sha1) on top of its
# dependencies as they are built for it (built once, then only those two cleaned and rebuilt), in a
# fresh target dir (dev profile, as CI's cargo test builds them).
# Writes docs/results/live-cost.md. Usage: scripts/measure-live-cost.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="$PWD/target/live-cost"
rm -rf "$CARGO_TARGET_DIR"
secs() { local s e; s=$(date +%s.%N); "$@" >/dev/null 2>&1; e=$(date +%s.%N); printf '%.1f' "$(echo "$e - $s" | bc)"; }
cargo build -q -p propsonar-audio
cpal_s=$(secs cargo build -q -p propsonar-audio --features cpal)
cargo build -q -p propsonar-web
cargo clean -q -p propsonar-web -p sha1
web_s=$(secs cargo build -q -p propsonar-web)
cat >docs/results/live-cost.md <<MD
# CI cost of \`listen\` and the web view

Command: \`scripts/measure-live-cost.sh\` ($(nproc) cores, load average $(cut -d' ' -f1 /proc/loadavg) when it ran; wall time,
dev profile, fresh target dir, dependencies of each step already built).

| step | wall time (s) |
|---|---|
| cpal stack (cpal, alsa, alsa-sys, dasp_sample) on top of propsonar-audio | $cpal_s |
| propsonar-web + sha1 on top of their dependencies (router with tokio, dialect, serde_json) | $web_s |

Debian packages: \`apt-get update && apt-get install libasound2-dev chromium\` took 51 s on this
machine (measured once by hand: an installed package cannot be timed again without removing it).
MD
rm -rf "$CARGO_TARGET_DIR"
cat docs/results/live-cost.md
