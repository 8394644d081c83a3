#!/usr/bin/env bash
# no_std proof for propsonar-dsp: builds it for thumbv7em-none-eabihf (Teensy 4.0's Cortex-M7) with
# --no-default-features, and checks its normal dependency tree holds no std-only crate.
# Toolchain: rustup's target if installed, else Debian's rustc-web + rust-web-src building `core`
# from source (DESIGN.md, "Building the firmware on these machines"). Unoptimised on purpose: the
# check is "it compiles for the target" (50-firmware.sh builds it optimised); 31-nostd-dialect.sh
# uses the same target dir and flags, so the `core` built here is reused there.
set -euo pipefail
cd "$(dirname "$0")/../.."

TARGET=thumbv7em-none-eabihf
TARGET_DIR="${CARGO_TARGET_DIR:-target}/thumbv7em"
FAST=(--config 'profile.dev.opt-level=0' --config 'profile.dev.debug=0'
      --config 'profile.dev.package."*".opt-level=0')

if command -v rustup >/dev/null 2>&1 && rustup target list --installed 2>/dev/null | grep -qx "$TARGET"; then
    echo "30-nostd-dsp: rustup target $TARGET"
    cargo build "${FAST[@]}" -p propsonar-dsp --no-default-features --target "$TARGET" \
        --target-dir "$TARGET_DIR" --quiet
else
    echo "30-nostd-dsp: Debian rustc-web, -Zbuild-std=core"
    RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo build "${FAST[@]}" -p propsonar-dsp \
        --no-default-features -Zbuild-std=core --target "$TARGET" \
        --target-dir "$TARGET_DIR" --quiet
fi

# Crates that need std (or an allocator) and must never reach the no_std build.
STD_ONLY='^(rustfft|realfft|std|alloc|transpose|primal-check|strength_reduce|num-integer|thiserror|serde_json|toml|rand|getrandom|proptest|criterion)$'
tree=$(cargo tree -p propsonar-dsp --no-default-features -e normal --prefix none --format '{p}' \
    | awk '{print $1}' | sort -u)
echo "30-nostd-dsp: normal dependencies: $(echo "$tree" | tr '\n' ' ')"
if offenders=$(echo "$tree" | grep -E "$STD_ONLY"); then
    echo "30-nostd-dsp: std-only crates in the no_std dependency tree: $offenders" >&2
    exit 1
fi
echo "30-nostd-dsp: ok"
