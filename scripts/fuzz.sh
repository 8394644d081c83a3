#!/usr/bin/env bash
# Runs the libFuzzer targets in fuzz/ (dialect_decoder, router_core) for SECONDS each (default 60).
# Builds with stable rustc's sanitizer-coverage flags (what cargo-fuzz passes); no nightly, no
# cargo-fuzz needed. Seeds: fuzz/corpus/<target> plus the firmware's recorded frames. Crashes are
# written to fuzz/artifacts/<target>/; exit status is non-zero if any target found one.
set -euo pipefail

seconds="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root/fuzz"
host="$(rustc -vV | sed -n 's/^host: //p')"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/fuzz/target}"
# cargo-fuzz's instrumentation, all stable -C flags; --cfg fuzzing as libfuzzer-sys expects.
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks"
# --target keeps build scripts and proc macros uninstrumented.
cargo build --release --target "$host" --bins

status=0
for target in dialect_decoder router_core; do
    corpus="$root/fuzz/corpus-run/$target"
    mkdir -p "$corpus" "$root/fuzz/artifacts/$target"
    cp "$root/fuzz/corpus/$target/"* "$corpus/"
    if [ "$target" = dialect_decoder ]; then
        cp "$root/firmware/fixtures/frames.bin" "$corpus/firmware-frames.bin"
    fi
    echo "== $target: ${seconds} s"
    if ! "$CARGO_TARGET_DIR/$host/release/$target" -max_total_time="$seconds" \
        -artifact_prefix="$root/fuzz/artifacts/$target/" "$corpus"; then
        echo "== $target: FAILED (see fuzz/artifacts/$target/)"
        status=1
    fi
done
exit "$status"
