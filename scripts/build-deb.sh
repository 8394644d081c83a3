#!/usr/bin/env bash
# Builds the Debian package of the propsonar binary with dpkg-deb alone (no cargo-deb to install):
# the binary, man pages and shell completions generated from its clap definitions, the systemd
# unit, the loopback-only default config as a conffile, and the maintainer scripts
# (packaging/, packaging/debian/). Depends comes from dpkg-shlibdeps when dpkg-dev is installed,
# else from the binary's NEEDED libraries and the packages that own them. Everything is written
# under target/ (the package tree in target/debian/root, the .deb in target/debian/).
# Usage: scripts/build-deb.sh [release|dev]   (default release; dev reuses a debug build, for CI)
# Prints the path of the .deb on its last line.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
profile="${1:-release}"
case "$profile" in
    release) bin_subdir=release; compress=(-Zxz -z9) ;;
    # light compression: the CI package is thrown away after the check
    dev) bin_subdir=debug; compress=(-Zgzip -z1) ;;
    *) echo "build-deb: unknown profile '$profile' (release, dev)" >&2; exit 2 ;;
esac
target_dir="${CARGO_TARGET_DIR:-$root/target}"
command -v dpkg-deb >/dev/null 2>&1 || { echo "build-deb: dpkg-deb not found (Debian only)" >&2; exit 1; }

# PROPSONAR_BIN: package this binary instead of building one (60-deb.sh passes the one that
# `cargo test --workspace` built: `cargo build -p propsonar` resolves other features and would
# compile the workspace again).
if [ -n "${PROPSONAR_BIN:-}" ]; then
    bin="$PROPSONAR_BIN"
    [ -x "$bin" ] || { echo "build-deb: PROPSONAR_BIN=$bin is not an executable" >&2; exit 2; }
else
    cargo build --quiet --profile "$profile" -p propsonar --bin propsonar
    bin="$target_dir/$bin_subdir/propsonar"
fi
version=$(cargo metadata --no-deps --format-version 1 \
    | python3 -c 'import json,sys; print(next(p["version"] for p in json.load(sys.stdin)["packages"] if p["name"] == "propsonar"))')
arch=$(dpkg --print-architecture)

out="$root/target/debian"
pkg="$out/root"
rm -rf "$pkg"
install -d "$pkg/DEBIAN" "$pkg/usr/bin" "$pkg/etc/propsonar" "$pkg/usr/share/man/man1" \
    "$pkg/usr/lib/systemd/system" "$pkg/usr/share/doc/propsonar" \
    "$pkg/usr/share/bash-completion/completions" "$pkg/usr/share/zsh/vendor-completions" \
    "$pkg/usr/share/fish/vendor_completions.d"
install -m 755 "$bin" "$pkg/usr/bin/propsonar"
install -m 644 packaging/propsonar.toml "$pkg/etc/propsonar/propsonar.toml"
install -m 644 packaging/propsonar.service "$pkg/usr/lib/systemd/system/propsonar.service"
install -m 644 README.md "$pkg/usr/share/doc/propsonar/README.md"
printf 'propsonar developers, MIT OR Apache-2.0\n' >"$pkg/usr/share/doc/propsonar/copyright"
# Man pages and completions from the binary's own clap definitions.
"$bin" man --out "$pkg/usr/share/man/man1" >/dev/null
gzip -9n "$pkg"/usr/share/man/man1/*.1
chmod 644 "$pkg"/usr/share/man/man1/*.1.gz
"$bin" completions bash >"$pkg/usr/share/bash-completion/completions/propsonar"
"$bin" completions zsh >"$pkg/usr/share/zsh/vendor-completions/_propsonar"
"$bin" completions fish >"$pkg/usr/share/fish/vendor_completions.d/propsonar.fish"

# Runtime dependencies of the binary.
depends=""
if command -v dpkg-shlibdeps >/dev/null 2>&1; then
    shl="$out/shlibdeps"
    rm -rf "$shl"; mkdir -p "$shl/debian"
    printf 'Source: propsonar\n\nPackage: propsonar\nArchitecture: any\n' >"$shl/debian/control"
    depends=$(cd "$shl" && dpkg-shlibdeps -O "$pkg/usr/bin/propsonar" 2>/dev/null \
        | sed -n 's/^shlibs:Depends=//p')
fi
if [ -z "$depends" ]; then
    libs=$(readelf -d "$pkg/usr/bin/propsonar" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
    owners=()
    for lib in $libs; do
        path=$(ldconfig -p | awk -v l="$lib" '$1 == l { print $NF; exit }')
        [ -n "$path" ] || { echo "build-deb: cannot find $lib" >&2; exit 1; }
        owner=$(dpkg -S "$(readlink -f "$path")" 2>/dev/null | head -n 1 | cut -d: -f1) \
            || owner=$(dpkg -S "$path" | head -n 1 | cut -d: -f1)
        owners+=("$owner")
    done
    depends=$(printf '%s\n' "${owners[@]}" | sort -u | paste -sd, | sed 's/,/, /g')
fi

size_kb=$(du -sk --exclude=DEBIAN "$pkg" | cut -f1)
sed -e "s/@VERSION@/$version/" -e "s/@ARCH@/$arch/" -e "s/@SIZE_KB@/$size_kb/" \
    -e "s/@DEPENDS@/$depends/" packaging/debian/control.in >"$pkg/DEBIAN/control"
echo /etc/propsonar/propsonar.toml >"$pkg/DEBIAN/conffiles"
for script in postinst prerm postrm; do
    install -m 755 "packaging/debian/$script" "$pkg/DEBIAN/$script"
done
(cd "$pkg" && find . -path ./DEBIAN -prune -o -type f -printf '%P\0' | sort -z \
    | xargs -0 md5sum) >"$pkg/DEBIAN/md5sums"

deb="$out/propsonar_${version}_${arch}.deb"
dpkg-deb --root-owner-group "${compress[@]}" --build "$pkg" "$deb" >/dev/null
echo "build-deb: $(dpkg-deb --show --showformat='${Package} ${Version} ${Architecture}' "$deb")," \
     "$(($(stat -c %s "$deb") / 1024)) KiB" >&2
echo "$deb"
