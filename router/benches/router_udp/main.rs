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

/// Rounds of the plan by default, and the environment variable that sets another count.
const DEFAULT_ROUNDS: usize = 3;
const MAX_ROUNDS: usize = 50;
const ROUNDS_VAR: &str = "ROUTER_BENCH_ROUNDS";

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

/// What one run shows, as the table prints it.
#[derive(Debug, Clone, Copy)]
struct Figures {
    offered: f64,
    delivered: f64,
    rate: f64,
    loss_percent: f64,
    p50_us: f64,
    p99_us: f64,
    cpu_s: f64,
    share_percent: f64,
    per_cpu_s: f64,
    allocations_per_frame: f64,
}

fn figures(row: &Row) -> Figures {
    let mut sorted = row.received.latencies_ns.clone();
    sorted.sort_unstable();
    let got = f64::from(row.received.frames);
    let cpu_s = row.cpu.as_secs_f64();
    Figures {
        offered: f64::from(row.offered),
        delivered: got,
        rate: got / row.received.first_to_last.as_secs_f64().max(1e-9),
        loss_percent: 100.0 * (1.0 - got / f64::from(row.offered)),
        p50_us: percentile_us(&sorted, 50.0),
        p99_us: percentile_us(&sorted, 99.0),
        cpu_s,
        // The run's CPU time over the time frames were offered plus the receiver's idle tail.
        share_percent: 100.0 * cpu_s / (row.offered_for + IDLE_END).as_secs_f64(),
        per_cpu_s: if cpu_s > 0.0 { got / cpu_s } else { f64::NAN },
        allocations_per_frame: match row.allocations {
            Some(n) if got > 0.0 => n as f64 / got,
            _ => f64::NAN,
        },
    }
}

/// The median of `values` (NaN if empty; NaNs sort last).
fn median(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len() % 2 == 1 {
        values[mid]
    } else {
        (values[mid - 1] + values[mid]) / 2.0
    }
}

/// Each figure's median over the rounds (each column on its own).
fn median_figures(runs: &[Figures]) -> Figures {
    let of = |f: fn(&Figures) -> f64| median(runs.iter().map(f).collect());
    Figures {
        offered: of(|r| r.offered),
        delivered: of(|r| r.delivered),
        rate: of(|r| r.rate),
        loss_percent: of(|r| r.loss_percent),
        p50_us: of(|r| r.p50_us),
        p99_us: of(|r| r.p99_us),
        cpu_s: of(|r| r.cpu_s),
        share_percent: of(|r| r.share_percent),
        per_cpu_s: of(|r| r.per_cpu_s),
        allocations_per_frame: of(|r| r.allocations_per_frame),
    }
}

fn print_figures(router: &str, load: &str, f: &Figures) {
    let per_cpu_s =
        if f.per_cpu_s.is_finite() { format!("{:.0}k", f.per_cpu_s / 1e3) } else { "-".into() };
    let allocations = if f.allocations_per_frame.is_finite() {
        format!("{:.2}", f.allocations_per_frame)
    } else {
        "-".into()
    };
    println!(
        "| {router} | {load} | {:.0} | {:.0} | {:.0} | {:.2} % | {:.0} µs | {:.0} µs | {:.3} s | {:.0} % | {per_cpu_s} | {allocations} |",
        f.offered, f.delivered, f.rate, f.loss_percent, f.p50_us, f.p99_us, f.cpu_s, f.share_percent,
    );
}

/// Rounds of the whole plan (each router once per round, alternating), from the environment.
fn rounds() -> usize {
    match std::env::var(ROUNDS_VAR) {
        Err(_) => DEFAULT_ROUNDS,
        Ok(text) => match text.parse::<usize>() {
            Ok(n) if (1..=MAX_ROUNDS).contains(&n) => n,
            _ => {
                eprintln!("{ROUNDS_VAR}={text}: want a whole number of rounds, 1 to {MAX_ROUNDS}");
                std::process::exit(2);
            }
        },
    }
}

/// One round of propsonar's router, in this process, on its own runtime.
fn measure_propsonar(epoch: Instant, rows: &mut Vec<Row>, notes: &mut Vec<String>) {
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
    if let Err(e) = measure(&propsonar, epoch, rows) {
        notes.push(e);
    }
    runtime.block_on(router.shutdown());
}

/// One round of mavlink-routerd as a child process.
fn measure_routerd(
    binary: &Path,
    repo_root: &Path,
    epoch: Instant,
    rows: &mut Vec<Row>,
    notes: &mut Vec<String>,
) {
    let (a, b) = (free_port(), free_port());
    let config = repo_root.join("target/router-bench-mavlink-router.conf");
    let routerd = peer::Routerd::start(binary, &config, a, b);
    let pid = routerd.pid();
    let reference = UnderTest {
        name: "mavlink-router",
        into: a,
        out: b,
        cpu: Box::new(move || cpu::threads_cpu(pid, |_| true)),
        allocations: Box::new(|| None),
    };
    if let Err(e) = measure(&reference, epoch, rows) {
        notes.push(e);
    }
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need: run only for bench.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let repo_root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let epoch = Instant::now();
    let rounds = rounds();
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let routerd = peer::routerd_path(&repo_root);
    if let Err(skipped) = &routerd {
        notes.push(skipped.clone());
    }
    // Which router goes first alternates too, so that a load that drifts over a round does not
    // favour one of them.
    for round in 0..rounds {
        let routerd_first = round % 2 == 1;
        if let (true, Ok(binary)) = (routerd_first, &routerd) {
            measure_routerd(binary, &repo_root, epoch, &mut rows, &mut notes);
        }
        measure_propsonar(epoch, &mut rows, &mut notes);
        if let (false, Ok(binary)) = (routerd_first, &routerd) {
            measure_routerd(binary, &repo_root, epoch, &mut rows, &mut notes);
        }
    }

    // The loads in plan order, then each router's rounds of each load.
    let mut loads: Vec<&str> = Vec::new();
    for row in &rows {
        if !loads.contains(&row.load.as_str()) {
            loads.push(&row.load);
        }
    }
    let runs_of = |router: &str, load: &str| -> Vec<Figures> {
        rows.iter().filter(|r| r.router == router && r.load == load).map(figures).collect()
    };
    println!("Medians over {rounds} rounds (each figure's own median; the routers alternate):\n");
    println!(
        "| router | load | offered | delivered | frames/s delivered | loss | p50 latency | p99 latency | router CPU | CPU share | frames per CPU-s | allocations per frame |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for router in ["propsonar", "mavlink-router"] {
        for load in &loads {
            let runs = runs_of(router, load);
            if !runs.is_empty() {
                print_figures(router, load, &median_figures(&runs));
            }
        }
    }
    if routerd.is_ok() {
        println!("\npropsonar over mavlink-router, round by round (frames per CPU-s: higher is better; p99: lower is better):\n");
        println!(
            "| load | frames per CPU-s ratio per round | median | p99 ratio per round | median |"
        );
        println!("|---|---|---|---|---|");
        for load in &loads {
            let (ours, theirs) = (runs_of("propsonar", load), runs_of("mavlink-router", load));
            let pairs = ours.iter().zip(&theirs);
            let speed: Vec<f64> = pairs.clone().map(|(o, t)| o.per_cpu_s / t.per_cpu_s).collect();
            let p99: Vec<f64> = pairs.map(|(o, t)| o.p99_us / t.p99_us).collect();
            let list =
                |v: &[f64]| v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", ");
            println!(
                "| {load} | {} | {:.2}x | {} | {:.2}x |",
                list(&speed),
                median(speed.clone()),
                list(&p99),
                median(p99.clone())
            );
        }
    }
    for note in notes {
        println!("\nNote: {note}");
    }
}
