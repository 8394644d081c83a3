#!/usr/bin/env bash
# Installs what the test command needs on a fresh Debian machine (idempotent, quiet when all is there).
# Debian packages: the thumbv7em cross toolchain (rustc-web + rust-web-src, rust-lld via lld-22, objcopy),
# QEMU for the Cortex-M7 run, libudev for serialport, ALSA headers for cpal (`propsonar listen` from a
# sound card), Chromium for the web view's headless test; PyPI: the real MAVLink peers (pymavlink, MAVProxy).
set -euo pipefail

APT_PACKAGES=(rustc-web cargo-web rust-web-src lld-22 binutils-arm-none-eabi qemu-system-arm
              libudev-dev pkg-config socat libasound2-dev chromium)
PIP_PACKAGES=(pymavlink MAVProxy pytest)

missing=()
for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "install-deps: apt-get install ${missing[*]}"
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! python3 -c "import pymavlink, MAVProxy, pytest" 2>/dev/null; then
    echo "install-deps: pip install ${PIP_PACKAGES[*]}"
    python3 -m pip install -q --disable-pip-version-check "${PIP_PACKAGES[@]}"
fi

# rustfmt and clippy come with rustup's default profile; add them where a minimal profile left them out.
if command -v rustup >/dev/null 2>&1; then
    cargo fmt --version >/dev/null 2>&1 || rustup component add rustfmt
    cargo clippy --version >/dev/null 2>&1 || rustup component add clippy
fi
