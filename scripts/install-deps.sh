#!/usr/bin/env bash
# Installs what the test command needs on a fresh Debian machine (idempotent, quiet when all is there).
# Usage: scripts/install-deps.sh [--host | --rest]   (default: both)
#   --host: what building the host workspace needs (libudev for serialport, ALSA headers for cpal
#           (`propsonar listen` from a sound card), pkg-config, rustfmt and clippy), so
#           scripts/test.sh can start compiling while the rest installs;
#   --rest: the thumbv7em cross toolchain (rustc-web + rust-web-src, rust-lld via lld-22, objcopy),
#           QEMU for the Cortex-M7 run, socat, Chromium for the web view's headless test, and from
#           PyPI the real MAVLink peers (pymavlink, MAVProxy) with pytest.
set -euo pipefail

HOST_APT=(libudev-dev libasound2-dev pkg-config)
REST_APT=(rustc-web cargo-web rust-web-src lld-22 binutils-arm-none-eabi qemu-system-arm socat
          chromium)
PIP_PACKAGES=(pymavlink MAVProxy pytest)

apt_install() {
    local missing=()
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    [ ${#missing[@]} -gt 0 ] || return 0
    echo "install-deps: apt-get install ${missing[*]}"
    local sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    # The package lists are fetched once per run of this script.
    if [ -z "${APT_UPDATED:-}" ]; then
        $sudo apt-get update -qq
        APT_UPDATED=1
    fi
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
}

host() {
    apt_install "${HOST_APT[@]}"
    # rustfmt and clippy come with rustup's default profile; add them where a minimal profile left
    # them out.
    if command -v rustup >/dev/null 2>&1; then
        cargo fmt --version >/dev/null 2>&1 || rustup component add rustfmt
        cargo clippy --version >/dev/null 2>&1 || rustup component add clippy
    fi
}

rest() {
    apt_install "${REST_APT[@]}"
    if ! python3 -c "import pymavlink, MAVProxy, pytest" 2>/dev/null; then
        echo "install-deps: pip install ${PIP_PACKAGES[*]}"
        python3 -m pip install -q --disable-pip-version-check "${PIP_PACKAGES[@]}"
    fi
}

case "${1:-}" in
    --host) host ;;
    --rest) rest ;;
    "") host; rest ;;
    *) echo "install-deps: unknown option '$1' (--host, --rest)" >&2; exit 2 ;;
esac
