//! UDP -> UDP forwarding through the router on loopback: frames/s at saturation and p50/p99
//! latency at 1k and 10k frames/s, next to plain loopback UDP without the router as a baseline.
//! Prints a Markdown report (scripts/bench-router.sh writes it to docs/results/router-bench.md).
//!
//! Topology: sender -> udp-server link "in" -> router -> udp-server link "out" -> receiver, the
//! router on a 2-worker tokio runtime as `propsonar run` uses. Each frame is a SYSTEM_TIME whose
//! time_unix_usec carries the send time (ns since the bench started) and time_boot_ms a counter.

use std::net::{SocketAddr, UdpSocket};
use std::thread;
use std::time::{Duration, Instant};

use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::SYSTEM_TIME_DATA;
use propsonar_dialect::MavMessage;
use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::{Router, RouterOptions, ServiceOptions};

/// Frames offered in the saturation run (as fast as one sender thread can send).
const SATURATION_FRAMES: u32 = 200_000;
/// Paced runs: (rate, duration).
const PACED_RUNS: [(u32, Duration); 2] =
    [(1_000, Duration::from_secs(3)), (10_000, Duration::from_secs(2))];
/// Frames before measuring (sockets, queues and caches warm).
const WARMUP_FRAMES: u32 = 500;
/// The receiver stops after this long without a frame.
const IDLE_END: Duration = Duration::from_millis(500);
/// Same worker count as `propsonar run`.
const WORKER_THREADS: usize = 2;

/// Sender of the measured frames (the sensor's ids).
const SENDER: (u8, u8) = (1, 158);
/// The receiver's ids for its hello frame (a ground station).
const RECEIVER: (u8, u8) = (255, 190);

/// SYSTEM_TIME frame from `ids` carrying the send time and a counter.
fn frame(ids: (u8, u8), seq: u32, sent_ns: u64) -> Vec<u8> {
    let message =
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: sent_ns, time_boot_ms: seq });
    let header =
        MavHeader { system_id: u32::from(ids.0), component_id: ids.1, sequence: seq as u8 };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("SYSTEM_TIME encodes");
    buf[..len].to_vec()
}

/// (counter, send time ns) back out of a received SYSTEM_TIME frame (payload offsets 0 and 8).
fn stamp_of(datagram: &[u8]) -> Option<(u32, u64)> {
    let payload = datagram.get(10..datagram.len().checked_sub(2)?)?;
    let mut padded = [0u8; 12];
    padded[..payload.len().min(12)].copy_from_slice(&payload[..payload.len().min(12)]);
    let sent_ns = u64::from_le_bytes(padded[..8].try_into().ok()?);
    let seq = u32::from_le_bytes(padded[8..12].try_into().ok()?);
    Some((seq, sent_ns))
}

/// What the receiver saw in one run.
struct Received {
    frames: u32,
    latencies_ns: Vec<u64>,
    first_to_last: Duration,
}

/// Receives until idle; latencies only for counters >= WARMUP_FRAMES.
fn receive(socket: &UdpSocket, epoch: Instant) -> Received {
    socket.set_read_timeout(Some(IDLE_END)).expect("set timeout");
    let mut buf = [0u8; 2048];
    let mut latencies_ns = Vec::new();
    let (mut frames, mut first, mut last) = (0u32, None, None);
    while let Ok(n) = socket.recv(&mut buf) {
        let now_ns = epoch.elapsed().as_nanos() as u64;
        let Some((seq, sent_ns)) = stamp_of(&buf[..n]) else { continue };
        if seq < WARMUP_FRAMES {
            continue;
        }
        frames += 1;
        first.get_or_insert(now_ns);
        last = Some(now_ns);
        latencies_ns.push(now_ns.saturating_sub(sent_ns));
    }
    let first_to_last = Duration::from_nanos(last.unwrap_or(0) - first.unwrap_or(0));
    Received { frames, latencies_ns, first_to_last }
}

/// Sends `count` frames to `to`, paced at `rate_hz` (None = as fast as possible).
fn send(socket: &UdpSocket, to: SocketAddr, count: u32, rate_hz: Option<u32>, epoch: Instant) {
    let start = Instant::now();
    for seq in 0..count {
        if let Some(rate) = rate_hz {
            let due = start + Duration::from_secs_f64(f64::from(seq) / f64::from(rate));
            loop {
                let now = Instant::now();
                if now >= due {
                    break;
                }
                let left = due - now;
                if left > Duration::from_micros(200) {
                    thread::sleep(left - Duration::from_micros(100));
                } else {
                    thread::yield_now();
                }
            }
        }
        let bytes = frame(SENDER, seq, epoch.elapsed().as_nanos() as u64);
        // A full socket buffer at saturation is part of what is measured: count it as offered.
        let _ = socket.send_to(&bytes, to);
    }
}

fn percentile_us(sorted_ns: &[u64], p: f64) -> f64 {
    if sorted_ns.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * (sorted_ns.len() - 1) as f64).round() as usize;
    sorted_ns[rank] as f64 / 1e3
}

/// One measured run: sender thread -> `to`, receiver on `rx`.
fn run(
    to: SocketAddr,
    rx: &UdpSocket,
    count: u32,
    rate_hz: Option<u32>,
    epoch: Instant,
) -> (Duration, Received) {
    let tx = UdpSocket::bind("127.0.0.1:0").expect("bind sender");
    let started = Instant::now();
    let sender = thread::spawn(move || send(&tx, to, count, rate_hz, epoch));
    let received = receive(rx, epoch);
    let offered_in = started.elapsed().saturating_sub(IDLE_END);
    sender.join().expect("sender thread");
    (offered_in, received)
}

/// The router with two UDP server links; returns it, the "in" address and a receiver known to "out".
fn start_router(runtime: &tokio::runtime::Runtime) -> (Router, SocketAddr, UdpSocket) {
    let port_of =
        || UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("free port");
    let (in_addr, out_addr) = (port_of(), port_of());
    let router = runtime.block_on(async {
        let router = Router::spawn(ServiceOptions {
            routing: RouterOptions::default(),
            status_interval: Duration::ZERO,
            tlog: None,
        });
        for (name, addr) in [("in", in_addr), ("out", out_addr)] {
            let mut config = LinkConfig::new(LinkSpec::UdpServer { bind: addr });
            config.name = name.into();
            link::start(config, router.handle()).await.expect("bind a server link");
        }
        router
    });
    let receiver = UdpSocket::bind("127.0.0.1:0").expect("bind receiver");
    // Make the receiver a known peer of "out" (its own ids, so the sender's frames may go to it).
    receiver.send_to(&frame(RECEIVER, u32::MAX, 0), out_addr).expect("hello to the router");
    thread::sleep(Duration::from_millis(200));
    (router, in_addr, receiver)
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need: run only for bench.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(WORKER_THREADS)
        .enable_all()
        .build()
        .expect("tokio runtime");
    let epoch = Instant::now();
    let (_router, in_addr, receiver) = start_router(&runtime);
    let direct_rx = UdpSocket::bind("127.0.0.1:0").expect("bind direct receiver");
    let direct_addr = direct_rx.local_addr().expect("bound");

    println!(
        "| path | offered | delivered | frames/s delivered | loss | p50 latency | p99 latency |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (label, to, rx) in
        [("router", in_addr, &receiver), ("direct UDP (baseline)", direct_addr, &direct_rx)]
    {
        let offered = SATURATION_FRAMES - WARMUP_FRAMES;
        let (_, got) = run(to, rx, SATURATION_FRAMES, None, epoch);
        report(label, "saturation", offered, &got);
        for (rate, duration) in PACED_RUNS {
            let count = rate * duration.as_secs() as u32 + WARMUP_FRAMES;
            let (_, got) = run(to, rx, count, Some(rate), epoch);
            report(label, &format!("{rate} frames/s"), count - WARMUP_FRAMES, &got);
        }
    }
}

fn report(label: &str, load: &str, offered: u32, got: &Received) {
    let mut sorted = got.latencies_ns.clone();
    sorted.sort_unstable();
    let rate = f64::from(got.frames) / got.first_to_last.as_secs_f64().max(1e-9);
    let loss = 100.0 * (1.0 - f64::from(got.frames) / f64::from(offered));
    println!(
        "| {label}, {load} | {offered} | {} | {rate:.0} | {loss:.2} % | {:.1} µs | {:.1} µs |",
        got.frames,
        percentile_us(&sorted, 50.0),
        percentile_us(&sorted, 99.0),
    );
}
