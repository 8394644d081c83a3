#!/usr/bin/env bash
# propsonar-dialect builds for the Teensy's target without std (thumbv7em-none-eabihf, no default
# features): rustup's target when installed, else Debian's rustc-web with core built from
# rust-web-src (DESIGN.md "Building the firmware on these machines"). Same target dir and flags as
# 30-nostd-dsp.sh, so `core` is built once. Unoptimised on purpose: the check is "it compiles for
# the target"; the firmware's own build (50-firmware.sh) compiles it optimised.
set -euo pipefail
cd "$(dirname "$0")/../.."
TARGET=thumbv7em-none-eabihf
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}/thumbv7em"
FAST=(--config 'profile.dev.opt-level=0' --config 'profile.dev.debug=0'
      --config 'profile.dev.package."*".opt-level=0')
if command -v rustup >/dev/null 2>&1 && rustup target list --installed 2>/dev/null | grep -qx "$TARGET"; then
    cargo build --quiet "${FAST[@]}" -p propsonar-dialect --no-default-features --target "$TARGET"
else
    RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo build --quiet "${FAST[@]}" \
        -p propsonar-dialect --no-default-features --target "$TARGET" -Zbuild-std=core
fi
lib="$CARGO_TARGET_DIR/$TARGET/debug/libpropsonar_dialect.rlib"
test -s "$lib" || { echo "31-nostd-dialect: $lib was not built" >&2; exit 1; }
echo "31-nostd-dialect: built $(basename "$lib") for $TARGET without std"
