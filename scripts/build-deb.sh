#!/usr/bin/env bash
# Builds the Debian package of the propsonar binary with cargo-deb (installed with `cargo install
# cargo-deb` when missing): binary, man pages and shell completions generated from the clap
# definitions, the systemd unit and the loopback-only default config (packaging/). Everything is
# written under target/ (the generated pages in target/packaging/, the .deb in target/debian/).
# Usage: scripts/build-deb.sh [release|dev]   (default release; dev reuses a debug build, for CI)
# Prints the path of the .deb on its last line.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
profile="${1:-release}"
case "$profile" in
    release) bin_subdir=release; deb_flags=() ;;
    # --fast: light compression, the CI package is thrown away after the check
    dev) bin_subdir=debug; deb_flags=(--fast) ;;
    *) echo "build-deb: unknown profile '$profile' (release, dev)" >&2; exit 2 ;;
esac
target_dir="${CARGO_TARGET_DIR:-$root/target}"

if ! command -v cargo-deb >/dev/null 2>&1; then
    echo "build-deb: installing cargo-deb" >&2
    cargo install --quiet --locked cargo-deb
fi

cargo build --quiet --profile "$profile" -p propsonar --bin propsonar
bin="$target_dir/$bin_subdir/propsonar"

# Man pages and completions from the binary's own clap definitions (paths in companion/Cargo.toml).
gen="$root/target/packaging"
rm -rf "$gen"
mkdir -p "$gen/man" "$gen/completions"
"$bin" man --out "$gen/man" >/dev/null
gzip -9n "$gen"/man/*.1
"$bin" completions bash >"$gen/completions/propsonar.bash"
"$bin" completions zsh >"$gen/completions/_propsonar"
"$bin" completions fish >"$gen/completions/propsonar.fish"

mkdir -p "$root/target/debian"
deb=$(cargo deb --quiet "${deb_flags[@]}" -p propsonar --no-build --profile "$profile" --output "$root/target/debian" | tail -n 1)
echo "build-deb: $(dpkg-deb --show --showformat='${Package} ${Version} ${Architecture}' "$deb")," \
     "$(($(stat -c %s "$deb") / 1024)) KiB" >&2
echo "$deb"
