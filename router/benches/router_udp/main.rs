//! UDP -> UDP forwarding on loopback, propsonar's router and mavlink-router side by side in one
//! run, driven by the same load generator (sendmmsg/recvmmsg): frames forwarded per router
//! CPU-second, saturation frames/s, loss, p50/p99 latency at 1k and 10k frames/s, CPU share.
//! Prints a Markdown table (scripts/bench-router.sh writes it to docs/results/router-bench.md).
//!
//! Topology for both: sender -> UDP server endpoint "a" -> router -> UDP server endpoint "b" ->
//! receiver, all on 127.0.0.1. propsonar's router runs in this process as `propsonar run` sets it
//! up (two `udp-server` links on a 2-worker tokio runtime, the links on the router's UDP thread);
//! its CPU time is that of its worker threads and UDP thread only (not the load generator's). mavlink-routerd runs as a child process; its CPU time
//! is that of all its threads. The two run one after the other, never at once. Heap allocations
//! on propsonar's router threads are counted too (per forwarded frame).

mod alloc_count;
mod cpu;
mod loadgen;
mod peer;

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::thread;
use std::time::{Duration, Instant};

use loadgen::{Offer, Received, IDLE_END, WARMUP_FRAMES};
use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::{Router, RouterOptions, ServiceOptions};

/// Frames offered in the saturation run (as fast as the sender can).
const SATURATION_FRAMES: u32 = 200_000;
/// Paced runs: (rate, duration).
const PACED_RUNS: [(u32, Duration); 2] =
    [(1_000, Duration::from_secs(3)), (10_000, Duration::from_secs(3))];
/// Same worker count as `propsonar run`.
const WORKER_THREADS: usize = 2;
/// Name of the in-process router's worker threads (whose CPU time is the router's); Linux keeps
/// 15 bytes of a thread name.
const ROUTER_THREAD: &str = "router-worker";
/// The router's UDP thread (its UDP links run there), counted as the router's too.
const UDP_THREAD: &str = propsonar_router::datagram_thread::THREAD_NAME;
#[global_allocator]
static ALLOCATOR: alloc_count::Counting = alloc_count::Counting;

/// How long a router may take to start forwarding.
const STARTUP_PATIENCE: Duration = Duration::from_secs(5);

/// One router under test: where to send, where to listen, how much CPU it has used.
struct UnderTest<'a> {
    name: &'a str,
    into: SocketAddr,
    out: SocketAddr,
    cpu: Box<dyn Fn() -> Duration + 'a>,
    /// Heap allocations the router has made so far, where they can be counted.
    allocations: Box<dyn Fn() -> Option<u64> + 'a>,
}

/// One run's figures.
struct Row {
    router: String,
    load: String,
    offered: u32,
    received: Received,
    cpu: Duration,
    allocations: Option<u64>,
    /// How long the sender offered frames.
    offered_for: Duration,
}

fn free_port() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("free port")
}

/// propsonar's router with two UDP server links on `runtime` (they run on the router's UDP
/// thread, whose allocations are counted too).
fn start_propsonar(runtime: &tokio::runtime::Runtime, a: SocketAddr, b: SocketAddr) -> Router {
    runtime.block_on(async {
        let router = Router::spawn(ServiceOptions {
            routing: RouterOptions::default(),
            status_interval: Duration::ZERO,
            tlog: None,
        });
        let udp_thread = router.handle().datagram_runtime();
        udp_thread.spawn(async { alloc_count::mark_this_thread() }).await.expect("UDP thread");
        for (name, addr) in [("a", a), ("b", b)] {
            let mut config = LinkConfig::new(LinkSpec::UdpServer { bind: addr });
            config.name = name.into();
            link::start(config, router.handle()).await.expect("bind a server link");
        }
        router
    })
}

/// Every run of the plan through one router.
fn measure(target: &UnderTest<'_>, epoch: Instant, rows: &mut Vec<Row>) -> Result<(), String> {
    let sender = UdpSocket::bind("127.0.0.1:0").expect("bind sender");
    let receiver = UdpSocket::bind("127.0.0.1:0").expect("bind receiver");
    if !loadgen::connect(&sender, target.into, &receiver, target.out, STARTUP_PATIENCE) {
        return Err(format!("{}: no frame came through within {STARTUP_PATIENCE:?}", target.name));
    }
    let mut plan = vec![("saturation".to_string(), SATURATION_FRAMES, None)];
    for (rate, duration) in PACED_RUNS {
        let count = rate * duration.as_secs() as u32 + WARMUP_FRAMES;
        plan.push((format!("{rate} frames/s"), count, Some(rate)));
    }
    for (run, (load, count, rate_hz)) in plan.into_iter().enumerate() {
        let offer = Offer { run: run as u32, count, rate_hz };
        let cpu_before = (target.cpu)();
        let allocations_before = (target.allocations)();
        let to = target.into;
        let tx = sender.try_clone().expect("clone sender");
        let started = Instant::now();
        let sending = thread::spawn(move || {
            loadgen::send(&tx, to, offer, epoch);
            started.elapsed()
        });
        let received = loadgen::receive(&receiver, offer.run, epoch);
        let offered_for = sending.join().expect("sender thread");
        let cpu = (target.cpu)().saturating_sub(cpu_before);
        let allocations =
            (target.allocations)().zip(allocations_before).map(|(after, before)| after - before);
        rows.push(Row {
            router: target.name.to_string(),
            load,
            offered: count - WARMUP_FRAMES,
            received,
            cpu,
            allocations,
            offered_for,
        });
    }
    Ok(())
}

fn percentile_us(sorted_ns: &[u64], p: f64) -> f64 {
    if sorted_ns.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * (sorted_ns.len() - 1) as f64).round() as usize;
    sorted_ns[rank] as f64 / 1e3
}

fn print_row(row: &Row) {
    let mut sorted = row.received.latencies_ns.clone();
    sorted.sort_unstable();
    let got = row.received.frames;
    let rate = f64::from(got) / row.received.first_to_last.as_secs_f64().max(1e-9);
    let loss = 100.0 * (1.0 - f64::from(got) / f64::from(row.offered));
    let cpu_s = row.cpu.as_secs_f64();
    let per_cpu_s =
        if cpu_s > 0.0 { format!("{:.0}k", f64::from(got) / cpu_s / 1e3) } else { "-".into() };
    // The run's CPU time over the time frames were offered plus the receiver's idle tail.
    let share = 100.0 * cpu_s / (row.offered_for + IDLE_END).as_secs_f64();
    let per_frame = row
        .allocations
        .filter(|_| got > 0)
        .map_or("-".into(), |n| format!("{:.2}", n as f64 / f64::from(got)));
    println!(
        "| {} | {} | {} | {got} | {rate:.0} | {loss:.2} % | {:.0} µs | {:.0} µs | {cpu_s:.3} s | {share:.0} % | {per_cpu_s} | {per_frame} |",
        row.router,
        row.load,
        row.offered,
        percentile_us(&sorted, 50.0),
        percentile_us(&sorted, 99.0),
    );
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need: run only for bench.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let repo_root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let epoch = Instant::now();
    let mut rows = Vec::new();
    let mut notes = Vec::new();

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(WORKER_THREADS)
        .thread_name(ROUTER_THREAD)
        .on_thread_start(alloc_count::mark_this_thread)
        .enable_all()
        .build()
        .expect("tokio runtime");
    let (a, b) = (free_port(), free_port());
    let router = start_propsonar(&runtime, a, b);
    let own_pid = std::process::id();
    let propsonar = UnderTest {
        name: "propsonar",
        into: a,
        out: b,
        cpu: Box::new(move || {
            cpu::threads_cpu(own_pid, |name| name == ROUTER_THREAD || name == UDP_THREAD)
        }),
        allocations: Box::new(|| Some(alloc_count::router_allocations())),
    };
    if let Err(e) = measure(&propsonar, epoch, &mut rows) {
        notes.push(e);
    }
    runtime.block_on(router.shutdown());
    drop(runtime);

    match peer::routerd_path(&repo_root) {
        Ok(binary) => {
            let (a, b) = (free_port(), free_port());
            let config = repo_root.join("target/router-bench-mavlink-router.conf");
            let routerd = peer::Routerd::start(&binary, &config, a, b);
            let pid = routerd.pid();
            let reference = UnderTest {
                name: "mavlink-router",
                into: a,
                out: b,
                cpu: Box::new(move || cpu::threads_cpu(pid, |_| true)),
                allocations: Box::new(|| None),
            };
            if let Err(e) = measure(&reference, epoch, &mut rows) {
                notes.push(e);
            }
        }
        Err(skipped) => notes.push(skipped),
    }

    println!(
        "| router | load | offered | delivered | frames/s delivered | loss | p50 latency | p99 latency | router CPU | CPU share | frames per CPU-s | allocations per frame |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for row in &rows {
        print_row(row);
    }
    for note in notes {
        println!("\nNote: {note}");
    }
}
