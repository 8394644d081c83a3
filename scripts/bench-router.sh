#!/usr/bin/env bash
# UDP -> UDP forwarding through the router on loopback (router/benches/router_udp.rs):
# frames/s at saturation, p50/p99 latency at 1k and 10k frames/s, and plain loopback UDP as a
# baseline. Writes docs/results/router-bench.md. Takes about a minute after the release build.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/router-bench.md
cargo bench --quiet -p propsonar-router --features tokio --bench router_udp --no-run
load="$(cut -d' ' -f1-3 /proc/loadavg)"
table="$(cargo bench --quiet -p propsonar-router --features tokio --bench router_udp)"
mkdir -p "$(dirname "$out")"
{
    echo "# Router benchmark: UDP -> UDP forwarding on loopback"
    echo
    echo "Command: \`scripts/bench-router.sh\` (runs \`cargo bench -p propsonar-router --features tokio --bench router_udp\`)."
    echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'),"
    echo "$(uname -sr); run on $(date -u +%Y-%m-%d), load average before the run: $load."
    echo "Other processes on the machine compete for the two cores: a high load average means the"
    echo "figures below are a floor, not the router's own limit."
    echo
    echo "Sender -> \`udp-server\` link -> router (2 tokio workers, as \`propsonar run\`) -> \`udp-server\`"
    echo "link -> receiver, all on 127.0.0.1. Frames are 24-byte MAVLink 2 SYSTEM_TIME carrying their"
    echo "send time; latency is receive time minus send time in the same process. \"saturation\" offers"
    echo "frames as fast as one sender thread can; \"delivered\" frames/s is measured at the receiver."
    echo "The baseline row sends the same frames straight to the receiver."
    echo
    echo "$table"
} > "$out"
cat "$out"
