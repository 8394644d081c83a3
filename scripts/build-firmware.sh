#!/usr/bin/env bash
# Cross-builds the firmware for thumbv7em-none-eabihf: the Teensy 4.0 image (firmware/firmware.hex,
# with its SHA-256 in firmware/firmware.hex.sha256, checkable by `sha256sum -c` in firmware/) and the QEMU mps2-an500 harness ELF, then prints flash/RAM use and fails if the Teensy image does
# not fit a Teensy 4.0 (1984 KiB flash; 512 KiB ITCM+DTCM; 512 KiB OCRAM).
# Usage: scripts/build-firmware.sh [teensy|qemu|all|nostd]   (default: all; nostd builds only
# propsonar-dsp, propsonar-dialect and propsonar-time as the firmware uses them, for
# scripts/checks/30-nostd.sh:
# same target dir, profile and flags, so the firmware build after it reuses them and `core`)
# Toolchain: rustup with the target installed, else Debian's rustc-web + rust-web-src with
# -Zbuild-std=core (rustup cannot add the target on machines without its download server).
set -euo pipefail
cd "$(dirname "$0")/../firmware"
what="${1:-all}"
TARGET=thumbv7em-none-eabihf
export CARGO_TARGET_DIR="${FIRMWARE_CROSS_TARGET_DIR:-$PWD/target/cross}"
OUT="$CARGO_TARGET_DIR/$TARGET/release"

if command -v rustup >/dev/null 2>&1 && rustup target list --installed 2>/dev/null | grep -qx "$TARGET"; then
    CARGO=(cargo)
    BUILD_STD=()
    echo "build-firmware: rustup toolchain with $TARGET installed"
elif [ -x /usr/bin/rustc ] && [ -x /usr/bin/cargo ] && [ -d /usr/lib/rustlib/src/rust/library/core ]; then
    # Debian's compiler builds core from rust-web-src; RUSTC_BOOTSTRAP unlocks -Zbuild-std on a
    # stable compiler. Clear rustup's overrides so they do not leak into /usr/bin/cargo.
    CARGO=(env -u RUSTUP_TOOLCHAIN -u RUSTC_WRAPPER RUSTC=/usr/bin/rustc RUSTDOC=/usr/bin/rustdoc
           RUSTC_BOOTSTRAP=1 /usr/bin/cargo)
    BUILD_STD=(-Zbuild-std=core)
    echo "build-firmware: Debian rustc $(/usr/bin/rustc --version | cut -d' ' -f2) with -Zbuild-std=core"
else
    echo "build-firmware: no thumbv7em toolchain: 'rustup target add $TARGET', or apt-get install" \
         "rustc-web cargo-web rust-web-src lld-22" >&2
    exit 2
fi

objcopy=""
for tool in arm-none-eabi-objcopy llvm-objcopy-22 llvm-objcopy rust-objcopy; do
    if command -v "$tool" >/dev/null 2>&1; then objcopy="$tool"; break; fi
done

build() { "${CARGO[@]}" build --quiet --release "${BUILD_STD[@]}" --target "$TARGET" "$@"; }

if [ "$what" = nostd ]; then
    build -p propsonar-dsp -p propsonar-dialect -p propsonar-time
    echo "build-firmware: propsonar-dsp, propsonar-dialect and propsonar-time built for $TARGET (no_std, the firmware's features)"
    exit 0
fi

if [ "$what" = all ] || [ "$what" = teensy ]; then
    build -p propsonar-firmware --bin propsonar-firmware
    elf="$OUT/propsonar-firmware"
    [ -n "$objcopy" ] || { echo "build-firmware: no objcopy (binutils-arm-none-eabi)" >&2; exit 2; }
    "$objcopy" -O ihex "$elf" firmware.hex
    "$objcopy" -O binary "$elf" "$OUT/propsonar-firmware.bin"
    sha256sum firmware.hex >firmware.hex.sha256
    echo "build-firmware: firmware/firmware.hex ($(wc -c <firmware.hex) bytes of Intel hex)," \
         "SHA-256 $(cut -d' ' -f1 firmware.hex.sha256) in firmware/firmware.hex.sha256"
    python3 - "$elf" "$OUT/propsonar-firmware.bin" <<'PY'
"""Flash and RAM use of the Teensy image, from the ELF section headers (VMA) and the flash image."""
import struct, sys
elf, image = sys.argv[1], sys.argv[2]
data = open(elf, "rb").read()
# ELF32 little-endian section headers: (name, type, flags, addr, offset, size, ...)
shoff, = struct.unpack_from("<I", data, 0x20)
shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x2E)
secs = [struct.unpack_from("<IIIIIIIIII", data, shoff + i * shentsize) for i in range(shnum)]
strtab = secs[shstrndx]
name = lambda s: data[strtab[4] + s[0]:].split(b"\0", 1)[0].decode()
SHF_ALLOC = 2
# i.MX RT1062 address windows: ITCM and DTCM (together the 512 KiB FlexRAM, split by
# firmware/build.rs), OCRAM2 (512 KiB).
regions = {"ITCM": (0x0000_0000, 512 * 1024), "DTCM": (0x2000_0000, 512 * 1024),
           "OCRAM": (0x2020_0000, 512 * 1024)}
used = {r: 0 for r in regions}
for s in secs:
    if not s[2] & SHF_ALLOC:
        continue
    for r, (base, size) in regions.items():
        if base <= s[3] < base + size:
            used[r] += s[5]
flash = len(open(image, "rb").read())
FLASH_CAP = 1984 * 1024
tcm, tcm_cap = used["ITCM"] + used["DTCM"], 512 * 1024
print(f"firmware size: flash {flash} B ({flash / 1024:.1f} of 1984 KiB)")
print(f"firmware size: ITCM {used['ITCM']} B (code), DTCM {used['DTCM']} B (vectors, data, bss, "
      f"stack), tightly coupled total {tcm / 1024:.1f} of 512 KiB")
print(f"firmware size: OCRAM {used['OCRAM']} B ({used['OCRAM'] / 1024:.1f} of 512 KiB; rodata, heap)")
fits = flash <= FLASH_CAP and tcm <= tcm_cap and used["OCRAM"] <= regions["OCRAM"][1]
if not fits:
    sys.exit("firmware size: does NOT fit a Teensy 4.0")
PY
fi

if [ "$what" = all ] || [ "$what" = qemu ]; then
    build -p propsonar-firmware-qemu
    echo "build-firmware: QEMU harness $OUT/propsonar-firmware-qemu"
fi
