#!/usr/bin/env bash
# RUSTC_WRAPPER of scripts/fuzz.sh. Adds the sanitizer-coverage flags (FUZZ_INSTRUMENT) only to
# the crates whose branches guide the fuzzer (ours, and the TOML parser the config loaders go
# through): tokio, libc, serde, rustfft and the rest build plain, a smaller and faster cold build.
# The fuzz package itself (its lib and targets) is compiled by clippy-driver with -D warnings, so
# the build is its clippy check too (a separate `cargo clippy` would check every dependency again).
set -euo pipefail
crate=""
previous=""
for arg in "$@"; do
    [ "$previous" != "--crate-name" ] || crate="$arg"
    previous="$arg"
done
# The dialect crate gets edge coverage without comparison tracing: its generated per-id lookups
# (crc_extra, payload lengths, default messages) are `match`es over ~470 ids that the scanner calls
# per candidate, and a traced switch calls libFuzzer's compare hook once per case (over half of
# the scanner target's time went there: 1.4-1.9k exec/s).
no_cmp="${FUZZ_INSTRUMENT:-}"
no_cmp="${no_cmp/-Cllvm-args=-sanitizer-coverage-trace-compares/}"
# shellcheck disable=SC2086 # FUZZ_INSTRUMENT is a list of flags
case "$crate" in
    propsonar_fuzz | scanner | router_core | dialect_decoder | firmware_input | config_loaders)
        exec clippy-driver "$@" -Dwarnings ${FUZZ_INSTRUMENT:-} ;;
    propsonar_dialect)
        exec "$@" $no_cmp ;;
    propsonar_* | toml | toml_edit | toml_datetime | winnow | serde_spanned)
        exec "$@" ${FUZZ_INSTRUMENT:-} ;;
    *) exec "$@" ;;
esac
