#!/usr/bin/env bash
# UDP -> UDP forwarding on loopback, propsonar's router and mavlink-router side by side in one run
# (router/benches/router_udp/): frames forwarded per router CPU-second, saturation frames/s, loss,
# p50/p99 latency at 1k and 10k frames/s, CPU share. mavlink-routerd is taken from
# $MAVLINK_ROUTERD or ../shared/peers/mavlink-routerd; without it only propsonar's rows are written
# (with a note saying so); then the frame scanner's criterion bench (ns/byte). Writes
# docs/results/router-bench.md. About 1.5 min after the release builds.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/router-bench.md
cargo bench --quiet -p propsonar-router --features tokio --bench router_udp --no-run
load="$(cut -d' ' -f1-3 /proc/loadavg)"
table="$(cargo bench --quiet -p propsonar-router --features tokio --bench router_udp)"
# The frame scanner alone (mav-dialect/benches/scanner.rs, 64 KiB per iteration): ns per byte.
scanner="$(cargo bench --quiet -p propsonar-dialect --bench scanner -- --warm-up-time 1 \
    --measurement-time 3 --noplot 2>/dev/null | awk '
    /^scanner\// { name = $1 }
    /time:/ {
        match($0, /\[[^]]*\]/); split(substr($0, RSTART + 1, RLENGTH - 2), v, " ")
        unit = v[4]; mult = 0
        if (unit == "ns") mult = 1; else if (unit == "µs" || unit == "us") mult = 1e3
        else if (unit == "ms") mult = 1e6; else if (unit == "s") mult = 1e9
        # (the "change: time: [-1% ...]" lines of a rerun are not times: skipped)
        if (mult > 0) printf("| %s | %.2f |\n", name, v[3] * mult / 65536)
    }')"
# The routing core alone (router/benches/router_core.rs): ns per frame with warm and cold caches,
# and, under callgrind's cache simulator where valgrind is installed, the last-level cache lines
# one cold frame misses (deterministic: the same on a loaded machine).
cargo bench --quiet -p propsonar-router --bench router_core --no-run
core="$(cargo bench --quiet -p propsonar-router --bench router_core)"
core_misses="valgrind not installed: no simulated cache misses"
if command -v valgrind > /dev/null; then
    core_bin="$(ls -t target/release/deps/router_core-* | grep -v '\.d$' | head -1)"
    callgrind_out="$(mktemp)"
    ROUTER_CORE_SIMULATED=1 valgrind --tool=callgrind --cache-sim=yes --LL=1048576,16,64 \
        --toggle-collect='*route_one*' --callgrind-out-file="$callgrind_out" "$core_bin" --bench \
        > /dev/null 2>&1
    # 300 cold frames (200 measured plus 100 warming up) and 300 warm ones are collected.
    core_misses="$(callgrind_annotate --show=Ir,ILmr,DLmr,DLmw "$callgrind_out" 2> /dev/null |
        grep 'PROGRAM TOTALS' | sed -E 's/\([^)]*\)//g' | tr -d , | awk '{
        printf("| %.0f | %.1f | %.1f | %.1f | %.1f |", $1 / 600, $2 / 300, $3 / 300, $4 / 300,
            ($2 + $3 + $4) / 300) }')"
    rm -f "$callgrind_out"
fi
mkdir -p "$(dirname "$out")"
{
    echo "# Router benchmark: UDP -> UDP forwarding on loopback, side by side with mavlink-router"
    echo
    echo "Command: \`scripts/bench-router.sh\` (runs \`cargo bench -p propsonar-router --features tokio --bench router_udp\`)."
    echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'),"
    echo "$(uname -sr); run on $(date -u '+%Y-%m-%d %H:%M UTC'), load average before the run: $load."
    echo "Other processes on the machine compete for the cores: with a high load average the"
    echo "absolute figures are a floor. The routers alternate, round by round (ROUTER_BENCH_ROUNDS,"
    echo "default 3; which goes first alternates too): the first table has each figure's median over"
    echo "the rounds, the second the ratio"
    echo "of the two routers in each round (one round's pair ran seconds apart, under the same load)."
    echo
    echo "Both routers: sender -> UDP server endpoint \"a\" -> router -> UDP server endpoint \"b\" ->"
    echo "receiver, on 127.0.0.1, with one load generator (sendmmsg/recvmmsg). propsonar's router runs"
    echo "in the bench process as \`propsonar run\` sets it up (two \`udp-server\` links, 2 tokio"
    echo "workers, each UDP link receiving on a thread of its own, their queues on the router's UDP"
    echo "thread); its CPU time is its worker threads', UDP thread's and receive threads' (run time"
    echo "from /proc schedstat), not the load generator's."
    echo "mavlink-routerd (../shared/peers, the README's config: two UDP server endpoints) runs as a"
    echo "child process; its CPU time is all of its threads'. Frames are 24-byte MAVLink 2 SYSTEM_TIME carrying their send time; latency is"
    echo "receive time minus send time in the same process. \"saturation\" offers 200k frames as fast"
    echo "as the sender can; \"frames per CPU-s\" is frames delivered over the router's CPU time in"
    echo "that run; \"CPU share\" is that CPU time over the run's wall time (offering + 0.5 s idle tail);"
    echo "\"allocations per frame\" counts heap allocations on propsonar's router threads (a counting"
    echo "global allocator in the bench) over the frames delivered."
    echo
    echo "$table"
    echo
    echo "## Routing core"
    echo
    echo "\`cargo bench -p propsonar-router --bench router_core\`: the sans-IO core alone routing one"
    echo "24-byte frame between two links (handle_bytes, poll_transmit, recycle), with warm caches"
    echo "(frames back to back) and cold ones (32 MiB walked between frames: at 1k frames/s the"
    echo "router's tables and code have left the caches before the next frame comes, so the lines"
    echo "a frame touches decide its cost)."
    echo
    echo "$core"
    echo
    echo "The same under callgrind's cache simulator (1 MiB last-level cache, a 4 MiB walk between"
    echo "frames; deterministic, whatever the load): instructions per frame, and last-level cache"
    echo "misses per cold frame (instruction reads, data reads, data writes)."
    echo
    echo "| instructions | instruction misses | data read misses | data write misses | all misses |"
    echo "|---|---|---|---|---|"
    echo "$core_misses"
    echo
    echo "## Frame scanner"
    echo
    echo "\`cargo bench -p propsonar-dialect --bench scanner\` (criterion, median of the run; 64 KiB"
    echo "streams pushed in 4 KiB pieces): random bytes, all 0xFE (every offset a magic byte whose"
    echo "MAVLink 1 header is impossible for its message, rejected before any checksum) and a"
    echo "stream of valid frames, with the router's and the decoder's policies."
    echo
    echo "| stream / policy | ns per byte |"
    echo "|---|---|"
    echo "$scanner"
} > "$out"
cat "$out"
