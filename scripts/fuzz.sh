#!/usr/bin/env bash
# Builds and runs the libFuzzer targets in fuzz/ (stable rustc with cargo-fuzz's sanitizer-coverage
# flags: no nightly, no cargo-fuzz needed).
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]   each target (default: all) for SECONDS (default 60)
#   scripts/fuzz.sh --record [SECONDS]      FUZZ_RUNS inputs (default 10^7) of scanner and
#                                           router_core (side by side unless FUZZ_PARALLEL=0),
#                                           then SECONDS (default 60) of each of the others;
#                                           writes docs/results/fuzz.md
#   scripts/fuzz.sh --build                 build only
#
# Seeds: fuzz/corpus/<target> (committed, read-only here) plus the firmware's recorded frames for
# the decoder (the other targets read a script, see fuzz/src/lib.rs). New inputs go to fuzz/corpus-run/<target>, crashes to fuzz/artifacts/<target>/
# (both ignored by git). Exit status 1 if any target crashed or failed, 2 for bad arguments.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
all_targets=(scanner router_core dialect_decoder firmware_input config_loaders)
# The targets --record runs for a fixed number of inputs.
counted_targets=(scanner router_core)
# The targets whose input is a script of pieces (fuzz/src/lib.rs).
script_targets=(scanner router_core firmware_input)
runs="${FUZZ_RUNS:-10000000}"

usage() { echo "usage: scripts/fuzz.sh [SECONDS] [TARGET...] | --record [SECONDS] | --build" >&2; exit 2; }

mode=time
case "${1:-}" in
    --record) mode=record; shift ;;
    --build) mode=build; shift ;;
    -*) usage ;;
esac
seconds=60
if [ $# -gt 0 ] && [[ " ${all_targets[*]} " != *" $1 "* ]]; then
    [[ "$1" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: SECONDS must be a positive integer, got '$1'" >&2; exit 2; }
    seconds="$1"
    shift
fi
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: FUZZ_RUNS must be a positive integer, got '$runs'" >&2; exit 2; }
targets=("$@")
[ "$mode" != record ] || [ ${#targets[@]} -eq 0 ] || usage
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for target in "${targets[@]}"; do
    [[ " ${all_targets[*]} " == *" $target "* ]] ||
        { echo "fuzz.sh: unknown target '$target' (targets: ${all_targets[*]})" >&2; exit 2; }
done

cd "$root/fuzz"
host="$(rustc -vV | sed -n 's/^host: //p')"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/fuzz/target}"
# cargo-fuzz's instrumentation, all stable -C flags, added by fuzz/rustc-wrapper.sh to the crates
# whose branches guide the fuzzer; --cfg fuzzing (libfuzzer-sys) and the checks apply to all.
export FUZZ_INSTRUMENT="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares"
export RUSTFLAGS="--cfg fuzzing -Cdebug-assertions -Coverflow-checks"
export RUSTC_WRAPPER="$root/fuzz/rustc-wrapper.sh"
# --target keeps build scripts and proc macros uninstrumented.
cargo build --release --target "$host" --bins --quiet
[ "$mode" != build ] || exit 0
bin_dir="$CARGO_TARGET_DIR/$host/release"

# run TARGET LOG LIBFUZZER-ARGS...: one libFuzzer run over the committed seeds; 0 if no crash.
run() {
    local target="$1" log="$2"
    shift 2
    local corpus="$root/fuzz/corpus-run/$target" artifacts="$root/fuzz/artifacts/$target"
    mkdir -p "$corpus" "$artifacts"
    if [ "$target" = dialect_decoder ]; then
        cp "$root/firmware/fixtures/frames.bin" "$corpus/firmware-frames.bin"
    fi
    # The script targets' work grows with the input (fuzz/src/lib.rs): 1 KB inputs are a few
    # frames past the scanner's buffer, and keep exec/s high. 4 KB for the others (libFuzzer would
    # take the largest seed's length: the firmware's 160 KB of recorded frames).
    local max_len=-max_len=4096
    [[ " ${script_targets[*]} " != *" $target "* ]] || max_len=-max_len=1024
    "$bin_dir/$target" "$@" "$max_len" -print_final_stats=1 -artifact_prefix="$artifacts/" \
        "$corpus" "$root/fuzz/corpus/$target" >"$log" 2>&1
}

logs="$CARGO_TARGET_DIR/fuzz-logs"
mkdir -p "$logs"

# fuzz_one TARGET: runs it (a number of inputs or seconds, by mode), prints a summary and writes
# its results-table row to $logs/TARGET.row; 1 if it crashed.
fuzz_one() {
    local target="$1" limit what result=ok
    if [ "$mode" = record ] && [[ " ${counted_targets[*]} " == *" $target "* ]]; then
        limit=-runs="$runs"
        what="$runs inputs"
    else
        limit=-max_total_time="$seconds"
        what="${seconds} s"
    fi
    echo "== $target: $what"
    local log="$logs/$target.log" start_ns
    start_ns=$(date +%s%N)
    if ! run "$target" "$log" "$limit"; then
        result=FAILED
        tail -n 30 "$log"
        echo "== $target: FAILED (crash input in fuzz/artifacts/$target/, log $log)"
    fi
    local elapsed=$(( ($(date +%s%N) - start_ns) / 1000000000 ))
    final_stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -n 1; }
    # The last status line: "#N ... cov: C ft: F corp: K/..."
    local last cov ft corp crashes
    last=$(grep -aE '^#[0-9]+' "$log" | tail -n 1 || true)
    cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
    ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
    corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
    crashes=$(find "$root/fuzz/artifacts/$target" -type f | wc -l)
    printf '== %s: %s inputs in %s s (%s exec/s), cov %s, features %s, corpus %s, crash files %s\n' \
        "$target" "$(final_stat number_of_executed_units)" "$elapsed" "$(final_stat average_exec_per_sec)" \
        "$cov" "$ft" "$corp" "$crashes"
    echo "| \`$target\` | $what | $(final_stat number_of_executed_units) | $elapsed | $(final_stat average_exec_per_sec) | $cov | $ft | $corp | $(final_stat peak_rss_mb) | $result ($crashes crash files) |" >"$logs/$target.row"
    [ "$result" = ok ]
}

status=0
if [ "$mode" = record ] && [ "${FUZZ_PARALLEL:-1}" = 1 ]; then
    # The long counted runs side by side (one core each), then the timed ones.
    pids=()
    for target in "${counted_targets[@]}"; do
        fuzz_one "$target" &
        pids+=("$!")
    done
    for pid in "${pids[@]}"; do wait "$pid" || status=1; done
    for target in "${targets[@]}"; do
        [[ " ${counted_targets[*]} " == *" $target "* ]] || fuzz_one "$target" || status=1
    done
else
    for target in "${targets[@]}"; do fuzz_one "$target" || status=1; done
fi
rows=()
for target in "${targets[@]}"; do rows+=("$(cat "$logs/$target.row")"); done

if [ "$mode" = record ]; then
    out="$root/docs/results/fuzz.md"
    # The hand-kept section (crashes found and fixed) survives a new record.
    kept=""
    if [ -f "$out" ]; then
        kept="$(sed -n '/^## Crashes found and fixed/,$p' "$out")"
    fi
    {
        echo "# Fuzzing (libFuzzer, stable rustc with sancov flags)"
        echo
        command="scripts/fuzz.sh --record $seconds"
        [ -z "${FUZZ_RUNS:-}" ] || command="FUZZ_RUNS=$runs $command"
        echo "Latest figures of \`$command\` ($(date -u +%Y-%m-%d), $(nproc) cores shared"
        echo "with other work; scanner and router_core side by side, then the others one at a time; one"
        echo "libFuzzer job each, from the committed seeds in \`fuzz/corpus/\` plus whatever earlier runs"
        echo "left in the ignored \`fuzz/corpus-run/\`). cov = covered code edges, features = libFuzzer's"
        echo "coverage features, corpus = inputs kept; a crash stops a run (result FAILED)."
        echo
        echo "| target | run | inputs | time (s) | exec/s | cov | features | corpus | peak RSS (MB) | result |"
        echo "|---|---|---|---|---|---|---|---|---|---|"
        printf '%s\n' "${rows[@]}"
        echo
        echo "What each target asserts: the module comment of \`fuzz/fuzz_targets/<target>.rs\`. CI"
        echo "(\`scripts/checks/70-fuzz.sh\`) runs each for a few seconds over the seeds."
        if [ -n "$kept" ]; then
            echo
            echo "$kept"
        fi
    } >"$out"
    echo "wrote $out"
fi
exit "$status"
