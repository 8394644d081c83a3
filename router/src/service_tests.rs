//! The router task under load, on tokio's paused clock: a flooding link loses only its own input
//! (counted), the other links keep forwarding, and shutdown returns promptly with the tlog flushed.

use std::time::Duration;

use tokio::sync::mpsc;

use crate::mavframe::{frame_crc, MessageTable};
use crate::tlog::{TlogReader, TlogWriter};
use crate::{InternalLink, LinkOptions, LinkSink, Router, RouterOptions, ServiceOptions};

/// One datagram of the flood: 2 KB of 0xFE, every offset a candidate (the 16 KB burst itself is
/// the sans-IO test's; here the point is the queueing).
const FLOOD_CHUNK_LEN: usize = 2 * 1024;
/// Bursts offered back to back, far more than a link's input queue holds.
const FLOOD_CHUNKS: usize = 400;

/// A MAVLink 2 HEARTBEAT from (sysid, compid) with sequence `seq`.
pub(crate) fn heartbeat(seq: u8, sysid: u8, compid: u8) -> Vec<u8> {
    let payload = [0u8, 0, 0, 0, 2, 3, 0, 4, 3];
    let mut frame = vec![0xFD, payload.len() as u8, 0, 0, seq, sysid, compid, 0, 0, 0];
    frame.extend_from_slice(&payload);
    let crc_extra = MessageTable::propsonar().get(0).map_or(0, |info| info.crc_extra);
    let crc = frame_crc(&frame[1..], crc_extra);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

fn router(tlog: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>) -> Router {
    Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::from_secs(1),
        tlog,
    })
}

async fn next(link: &mut InternalLink) -> Vec<u8> {
    link.rx.recv().await.expect("router runs").to_vec()
}

#[tokio::test(start_paused = true)]
async fn a_flooding_link_loses_its_own_input_only() {
    let router = router(None);
    let handle = router.handle();
    let mut gcs = router.add_internal_link("gcs").await.expect("router runs");
    let mut autopilot = router.add_internal_link("autopilot").await.expect("router runs");
    let (out_tx, _out_rx) = mpsc::channel(8);
    let options = LinkOptions { name: "noisy".into(), ..LinkOptions::default() };
    let noisy = handle.attach(options, LinkSink::Frames(out_tx)).await.expect("router runs");
    // The flood arrives faster than anyone reads it: all of it is offered before the router runs.
    for _ in 0..FLOOD_CHUNKS {
        noisy.offer(vec![0xFE; FLOOD_CHUNK_LEN], true).expect("router runs");
    }
    for seq in 0..20 {
        let beat = heartbeat(seq, 1, 1);
        autopilot.tx.send(beat.clone()).await.expect("router runs");
        assert_eq!(next(&mut gcs).await, beat, "heartbeat {seq} from the autopilot");
        let beat = heartbeat(seq, 255, 190);
        gcs.tx.send(beat.clone()).await.expect("router runs");
        assert_eq!(next(&mut autopilot).await, beat, "heartbeat {seq} from the GCS");
    }
    let report = handle.counters().await.expect("router runs");
    let counters = |name: &str| report.iter().find(|r| r.name == name).expect("listed").counters;
    let flooded = counters("noisy");
    assert!(flooded.rx_overflow > 0, "the flood overflowed its own queue: {flooded:?}");
    assert!(flooded.rx_overflow < FLOOD_CHUNKS as u64);
    for name in ["gcs", "autopilot"] {
        let c = counters(name);
        assert_eq!((c.rx_frames, c.rx_overflow, c.tx_dropped), (20, 0, 0), "{name}: {c:?}");
    }
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn shutdown_returns_under_a_flood_and_flushes_the_tlog() {
    let path = std::env::temp_dir().join(format!("propsonar-router-{}.tlog", std::process::id()));
    let file = std::fs::File::create(&path).expect("temp file");
    let router = router(Some(TlogWriter::new(std::io::BufWriter::new(file))));
    let handle = router.handle();
    let mut gcs = router.add_internal_link("gcs").await.expect("router runs");
    let autopilot = router.add_internal_link("autopilot").await.expect("router runs");
    let beat = heartbeat(0, 1, 1);
    autopilot.tx.send(beat.clone()).await.expect("router runs");
    assert_eq!(next(&mut gcs).await, beat);
    let (out_tx, _out_rx) = mpsc::channel(8);
    let options = LinkOptions { name: "noisy".into(), ..LinkOptions::default() };
    let noisy = handle.attach(options, LinkSink::Frames(out_tx)).await.expect("router runs");
    // A flooder that never stops on its own: it ends only when the router is gone.
    let flooder = tokio::spawn(async move {
        let mut offered = 0u64;
        while noisy.offer(vec![0xFE; FLOOD_CHUNK_LEN], true).is_ok() {
            offered += 1;
            tokio::task::yield_now().await;
        }
        offered
    });
    for _ in 0..50 {
        tokio::task::yield_now().await;
    }
    let started = tokio::time::Instant::now();
    router.shutdown().await;
    assert!(started.elapsed() < Duration::from_secs(1));
    let offered = flooder.await.expect("flooder ends once the router is gone");
    assert!(offered > 0);
    // The heartbeat was logged and flushed before shutdown returned.
    let bytes = std::fs::read(&path).expect("tlog written");
    let _ = std::fs::remove_file(&path);
    let mut reader = TlogReader::new(&bytes[..]);
    let (_, first) = reader.next_record().expect("readable").expect("one record");
    assert_eq!(first, beat);
}

/// Frames queued by an internal link that then goes away.
const FRAMES: u8 = 200;

/// A router whose "sensor" link hands [`FRAMES`] heartbeats over and is dropped, and its "gcs"
/// link, which should get them all.
async fn handed_over_then_gone() -> (Router, InternalLink) {
    let router = router(None);
    let gcs = router.add_internal_link("gcs").await.expect("router runs");
    let sensor = router.add_internal_link("sensor").await.expect("router runs");
    for seq in 0..FRAMES {
        sensor.tx.send(heartbeat(seq, 1, 158)).await.expect("room in the input queue");
    }
    drop(sensor);
    (router, gcs)
}

#[tokio::test(start_paused = true)]
async fn frames_handed_over_just_before_shutdown_are_still_routed() {
    // Queued, none routed yet (the router task has not run since): then the shutdown.
    let (router, mut gcs) = handed_over_then_gone().await;
    router.shutdown().await;
    let mut got = Vec::new();
    while let Some(frame) = gcs.rx.recv().await {
        got.push(frame[4]);
    }
    assert_eq!(got, (0..FRAMES).collect::<Vec<u8>>(), "every frame, in order");
}

#[tokio::test(start_paused = true)]
async fn frames_of_a_link_that_goes_away_are_still_routed() {
    // Gone: its task hands over what it holds, then detaches the link.
    let (router, mut gcs) = handed_over_then_gone().await;
    let mut got = Vec::new();
    while got.len() < usize::from(FRAMES) {
        match tokio::time::timeout(Duration::from_secs(1), gcs.rx.recv()).await {
            Ok(Some(frame)) => got.push(frame[4]),
            _ => break,
        }
    }
    assert_eq!(got, (0..FRAMES).collect::<Vec<u8>>(), "every frame, in order");
    router.shutdown().await;
}

/// `listen`'s shutdown on a multi-thread runtime (as `propsonar listen` runs it): the sensor's
/// last frames are handed over, its sender dropped, and the router shut down at once, while the
/// machine is busy (here: a worker blocked for a while, as an overloaded machine deschedules
/// one). Every frame still reaches the ground station, every time.
#[test]
fn frames_handed_over_right_before_a_shutdown_on_a_busy_multi_thread_runtime_all_arrive() {
    const ROUNDS: usize = 40;
    const LAST: u8 = 20;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    for round in 0..ROUNDS {
        let got = runtime.block_on(async {
            let router = router(None);
            let mut gcs = router.add_internal_link("gcs").await.expect("router runs");
            let sensor = router.add_internal_link("sensor").await.expect("router runs");
            let tx = sensor.tx.clone();
            drop(sensor);
            // The sensor's last frames from a thread of its own (listen's estimator), then its
            // sender dropped; a worker is held up meanwhile.
            let producer = std::thread::spawn(move || {
                for seq in 0..LAST {
                    tx.blocking_send(heartbeat(seq, 1, 158)).expect("room");
                }
            });
            tokio::spawn(async { std::thread::sleep(Duration::from_millis(30)) });
            producer.join().expect("producer");
            router.shutdown().await;
            let mut got = Vec::new();
            while let Some(frame) = gcs.rx.recv().await {
                got.push(frame[4]);
            }
            got
        });
        assert_eq!(got, (0..LAST).collect::<Vec<u8>>(), "round {round}: every frame, in order");
    }
}
