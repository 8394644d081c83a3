//! The sans-IO routing core's cost for one frame (a 24-byte MAVLink 2 SYSTEM_TIME from a sensor
//! link to a ground-station link: handle_bytes, poll_transmit, recycle), with warm caches (frames
//! back to back) and with cold caches (a 32 MiB walk between frames, as when frames come 1 ms
//! apart on a machine doing other work: at 1k frames/s the router's tables and code have left
//! the caches before the next frame). Median and p90 ns per frame; no sockets, so the figure is
//! the router's own work only, stable on a loaded machine.
//! `cargo bench -p propsonar-router --bench router_core` (scripts/bench-router.sh runs it).

use std::hint::black_box;
use std::time::Instant as WallClock;

use propsonar_dialect::frame::frame_crc;
use propsonar_router::mavframe::MessageTable;
use propsonar_router::{LinkId, LinkOptions, RouterCore, RouterOptions, Verdict};
use propsonar_time::Instant;

/// Frames measured per case.
const FRAMES: usize = 4000;
/// Bytes walked between frames in the cold case (beyond any last-level cache here).
const EVICT_BYTES: usize = 32 << 20;
/// Cache line size walked by the eviction.
const LINE: usize = 64;
const SYSTEM_TIME: u32 = 2;

/// SYSTEM_TIME from the sensor (1/158), sequence `seq`.
fn frame(seq: u8) -> Vec<u8> {
    let table = MessageTable::propsonar();
    let id = SYSTEM_TIME.to_le_bytes();
    let mut frame = vec![0xFD, 12, 0, 0, seq, 1, 158, id[0], id[1], id[2]];
    frame.extend_from_slice(&u64::from(seq).to_le_bytes());
    frame.extend_from_slice(&u32::from(seq).to_le_bytes());
    let crc_extra = table.get(SYSTEM_TIME).map_or(0, |info| info.crc_extra);
    let crc = frame_crc(&frame[1..], crc_extra);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

/// Touches every line of `buffer` (reads and writes, so that dirty lines are evicted too).
fn evict(buffer: &mut [u8]) {
    for i in (0..buffer.len()).step_by(LINE) {
        buffer[i] = buffer[i].wrapping_add(1);
    }
    black_box(&buffer);
}

/// One frame through the core, as the router's I/O side does it (callgrind's
/// `--toggle-collect=*route_one*` counts only this).
#[inline(never)]
fn route_one(core: &mut RouterCore, now: Instant, from: LinkId, bytes: &[u8]) {
    core.handle_bytes(now, from, bytes, true);
    while let Some(transmit) = core.poll_transmit() {
        assert_eq!(transmit.verdict, Verdict::Forwarded);
        black_box(&transmit);
        core.recycle(transmit);
    }
}

/// ns per frame, sorted.
fn measure(cold: bool) -> Vec<u64> {
    let mut core = RouterCore::new(RouterOptions::default(), MessageTable::propsonar());
    let sensor = core.add_link(LinkOptions { name: "sensor".into(), ..LinkOptions::default() });
    let _gcs = core.add_link(LinkOptions { name: "gcs".into(), ..LinkOptions::default() });
    let frames: Vec<Vec<u8>> = (0..=255u8).map(frame).collect();
    // Under a cache simulator (valgrind --tool=callgrind --cache-sim=yes --LL=1048576,16,64):
    // fewer frames and a walk just beyond its last-level cache.
    let simulated = std::env::var_os("ROUTER_CORE_SIMULATED").is_some();
    let (count, evict_bytes) = if simulated { (200, 4 << 20) } else { (FRAMES, EVICT_BYTES) };
    let mut buffer = vec![0u8; if cold { evict_bytes } else { 0 }];
    let mut times = Vec::with_capacity(count);
    for i in 0..count + 100 {
        if cold {
            evict(&mut buffer);
        }
        let bytes = &frames[i % frames.len()];
        let now = Instant::from_millis(i as u64);
        let started = WallClock::now();
        route_one(&mut core, now, sensor, bytes);
        let took = started.elapsed().as_nanos() as u64;
        // The first frames teach the table and fill the spare buffers.
        if i >= 100 {
            times.push(took);
        }
    }
    times.sort_unstable();
    times
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need: run only for bench.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    println!("| routing core, one 24-byte frame | median | p90 |");
    println!("|---|---|---|");
    for (label, cold) in [
        ("warm caches (back to back)", false),
        ("cold caches (32 MiB walked between frames)", true),
    ] {
        let times = measure(cold);
        let at = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
        println!("| {label} | {} ns | {} ns |", at(0.5), at(0.9));
    }
}
