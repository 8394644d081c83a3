#!/usr/bin/env bash
# no_std proof for propsonar-dsp, propsonar-dialect and propsonar-time: builds them for
# thumbv7em-none-eabihf (Teensy 4.0's Cortex-M7) with the features the firmware uses (none: no
# `std`, no alloc), in the firmware's cross target dir with its release profile, so 50-firmware.sh reuses these builds and
# `core` (one build per profile and target). Then checks that none has a feature on and that
# their normal dependency trees hold no std-only crate.
# Toolchain: scripts/build-firmware.sh picks rustup's target if installed, else Debian's rustc-web
# + rust-web-src building `core` from source (DESIGN.md, "Building the firmware on these machines").
# lane: own-target
set -euo pipefail
cd "$(dirname "$0")/../.."
TARGET=thumbv7em-none-eabihf

bash scripts/build-firmware.sh nostd

# Crates that need std (or an allocator) and must never reach the no_std build.
STD_ONLY='^(rustfft|realfft|std|alloc|transpose|primal-check|strength_reduce|num-integer|thiserror|serde_json|toml|rand|getrandom|proptest|criterion|tokio|mavlink)$'
cd firmware
for crate in propsonar-dsp propsonar-dialect propsonar-time; do
    features=$(cargo tree -p "$crate" -e normal --target "$TARGET" --prefix none --depth 0 \
        --format '{f}')
    if [ -n "$features" ]; then
        echo "30-nostd: $crate is built for the firmware with features [$features]" >&2
        exit 1
    fi
    # proc-macro crates run on the host at build time; they are not in the image.
    tree=$(cargo tree -p "$crate" -e normal,no-proc-macro --target "$TARGET" --prefix none \
        --format '{p}' | awk 'NF {print $1}' | sort -u)
    echo "30-nostd: $crate normal dependencies: $(echo "$tree" | tr '\n' ' ')"
    if offenders=$(echo "$tree" | grep -E "$STD_ONLY"); then
        echo "30-nostd: std-only crates in $crate's no_std dependency tree: $offenders" >&2
        exit 1
    fi
done
echo "30-nostd: ok"
