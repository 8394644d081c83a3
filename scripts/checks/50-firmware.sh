#!/usr/bin/env bash
# Firmware (its own workspace, firmware/): fmt + clippy + host tests of the app library; cross-build
# of the Teensy 4.0 image (size must fit) and of the QEMU harness; the QEMU Cortex-M7 run of the
# recorded-frames fixture must match the host run within 1 mm; reports the CPU share at 600 MHz.
# `--record` writes that report to docs/results/firmware-cpu.md; without it (CI) the report goes to
# firmware/target/firmware-cpu.md, so running the check never rewrites a tracked file.
# lane: own-target
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
mkdir -p "$root/firmware/target"
results="$root/firmware/target/firmware-cpu.md"
[ "${1:-}" = --record ] && results="$root/docs/results/firmware-cpu.md"
host_target="$root/firmware/target/host"

(
    cd firmware
    export CARGO_TARGET_DIR="$host_target"
    cargo fmt -p propsonar-firmware -p propsonar-firmware-qemu --check
    cargo clippy --quiet --workspace --all-targets --features std -- -D warnings
    cargo test --quiet --features std
)

bash scripts/build-firmware.sh all

out_dir=$(mktemp -d)
trap 'rm -rf "$out_dir"' EXIT
elf="$root/firmware/target/cross/thumbv7em-none-eabihf/release/propsonar-firmware-qemu"
# -icount shift=0: one virtual nanosecond per instruction, so the harness's SysTick counts
# instructions (it calibrates the ratio itself). Bounded: the run takes a few seconds.
timeout 300 qemu-system-arm -M mps2-an500 -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf" >"$out_dir/qemu.txt"
(
    cd firmware
    CARGO_TARGET_DIR="$host_target" cargo run --quiet --features std --example fixture_host \
        -- fixtures/frames.bin >"$out_dir/host.txt"
)
python3 firmware/compare_runs.py "$out_dir/host.txt" "$out_dir/qemu.txt" \
    --results "$results"
echo "50-firmware: report in ${results#"$root"/}"
