#!/usr/bin/env bash
# UDP -> UDP forwarding on loopback, propsonar's router and mavlink-router side by side in one run
# (router/benches/router_udp/): frames forwarded per router CPU-second, saturation frames/s, loss,
# p50/p99 latency at 1k and 10k frames/s, CPU share. mavlink-routerd is taken from
# $MAVLINK_ROUTERD or ../shared/peers/mavlink-routerd; without it only propsonar's rows are written
# (with a note saying so). Writes docs/results/router-bench.md. About 30 s after the release build.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/router-bench.md
cargo bench --quiet -p propsonar-router --features tokio --bench router_udp --no-run
load="$(cut -d' ' -f1-3 /proc/loadavg)"
table="$(cargo bench --quiet -p propsonar-router --features tokio --bench router_udp)"
mkdir -p "$(dirname "$out")"
{
    echo "# Router benchmark: UDP -> UDP forwarding on loopback, side by side with mavlink-router"
    echo
    echo "Command: \`scripts/bench-router.sh\` (runs \`cargo bench -p propsonar-router --features tokio --bench router_udp\`)."
    echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'),"
    echo "$(uname -sr); run on $(date -u '+%Y-%m-%d %H:%M UTC'), load average before the run: $load."
    echo "Other processes on the machine compete for the cores: with a high load average the"
    echo "absolute figures are a floor; the two routers ran minutes apart under the same load."
    echo
    echo "Both routers: sender -> UDP server endpoint \"a\" -> router -> UDP server endpoint \"b\" ->"
    echo "receiver, on 127.0.0.1, with one load generator (sendmmsg/recvmmsg). propsonar's router runs"
    echo "in the bench process as \`propsonar run\` sets it up (two \`udp-server\` links, 2 tokio"
    echo "workers); its CPU time is its worker threads' (utime + stime from /proc schedstat), not the"
    echo "load generator's. mavlink-routerd (../shared/peers, the README's config: two UDP server"
    echo "endpoints) runs as a child process; its CPU time is all of its threads'. They run one after"
    echo "the other. Frames are 24-byte MAVLink 2 SYSTEM_TIME carrying their send time; latency is"
    echo "receive time minus send time in the same process. \"saturation\" offers 200k frames as fast"
    echo "as the sender can; \"frames per CPU-s\" is frames delivered over the router's CPU time in"
    echo "that run; \"CPU share\" is that CPU time over the run's wall time (offering + 0.5 s idle tail)."
    echo
    echo "$table"
} > "$out"
cat "$out"
