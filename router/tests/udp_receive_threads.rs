//! UDP links on a multi-thread runtime, as `propsonar run` sets them up: each receives on a
//! thread of its own (blocking `recvmmsg`, no readiness wake-up). Frames cross a server link and
//! a client link both ways, and the router's shutdown, under a flood, ends every receive thread
//! within 1 s and frees the ports before it returns. A test binary of its own, so that the threads it counts by name are
//! its own.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::HEARTBEAT_DATA;
use propsonar_dialect::MavMessage;
use propsonar_router::datagram_thread::THREAD_NAME;
use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::{Router, RouterOptions, ServiceOptions};

/// Real time here: generous, a loaded CI machine included.
const PATIENCE: Duration = Duration::from_secs(5);

fn heartbeat(sysid: u8, sequence: u8) -> Vec<u8> {
    let header = MavHeader { system_id: u32::from(sysid), component_id: 1, sequence };
    let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("the frame encodes");
    buf[..len].to_vec()
}

fn loopback() -> UdpSocket {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind a loopback port");
    socket.set_read_timeout(Some(PATIENCE)).expect("a read timeout");
    socket
}

/// Threads of this process named as the router's UDP threads.
fn udp_threads() -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0 };
    tasks
        .flatten()
        .filter(|t| {
            std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == THREAD_NAME)
        })
        .count()
}

/// Waits until `count` threads carry the UDP threads' name (a new thread names itself once it
/// runs), at most [`PATIENCE`]; the count seen last.
fn udp_threads_become(count: usize) -> usize {
    let deadline = std::time::Instant::now() + PATIENCE;
    loop {
        let now = udp_threads();
        if now == count || std::time::Instant::now() > deadline {
            return now;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Receives on `socket` until a frame from `sysid` with `sequence` comes (others are skipped).
fn expect_frame(socket: &UdpSocket, sysid: u8, sequence: u8) -> SocketAddr {
    let mut buf = [0u8; 512];
    loop {
        let (n, from) = socket.recv_from(&mut buf).unwrap_or_else(|e| {
            panic!("no frame from system {sysid} (sequence {sequence}) within {PATIENCE:?}: {e}")
        });
        if n > 5 && buf[5] == sysid && buf[4] == sequence {
            return from;
        }
    }
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn udp_links_receive_on_threads_of_their_own_and_shutdown_under_a_flood_ends_them() {
    let before = udp_threads();
    let router = Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    });
    // A server link "gcs" and a client link to a peer "autopilot" that listens.
    let server = loopback().local_addr().expect("a free port");
    let mut config = LinkConfig::new(LinkSpec::UdpServer { bind: server });
    config.name = "gcs".into();
    link::start(config, router.handle()).await.expect("bind the server link");
    let autopilot = loopback();
    let remote = autopilot.local_addr().expect("bound");
    let mut config = LinkConfig::new(LinkSpec::UdpClient { remote });
    config.name = "autopilot".into();
    link::start(config, router.handle()).await.expect("start the client link");
    // The router's UDP thread and one receive thread per link.
    assert_eq!(udp_threads_become(before + 3), before + 3, "UDP thread + two receive threads");

    let gcs = loopback();
    let client_port = tokio::task::spawn_blocking(move || {
        for round in 0..20u8 {
            gcs.send_to(&heartbeat(255, round), server).expect("send to the server link");
            let client = expect_frame(&autopilot, 255, round);
            autopilot.send_to(&heartbeat(1, round), client).expect("answer the client link");
            assert_eq!(expect_frame(&gcs, 1, round), server, "the answer comes from the server");
        }
        autopilot.local_addr().expect("bound")
    })
    .await
    .expect("the exchange");
    assert_eq!(client_port, remote);

    // A flood of 0xFE datagrams on the server link while the router shuts down: issue 12's
    // bound, 1 s, holds for the receive threads too.
    let flooding = Arc::new(AtomicBool::new(true));
    let flooder = {
        let flooding = flooding.clone();
        let noisy = loopback();
        std::thread::spawn(move || {
            let mut sent = 0u64;
            while flooding.load(Ordering::Relaxed) {
                if noisy.send_to(&[0xFE; 1024], server).is_ok() {
                    sent += 1;
                }
            }
            sent
        })
    };
    std::thread::sleep(Duration::from_millis(100));
    let shutting_down = std::time::Instant::now();
    router.shutdown().await;
    let took = shutting_down.elapsed();
    flooding.store(false, Ordering::Relaxed);
    assert!(flooder.join().expect("the flooder") > 0, "the flood ran");
    assert!(took < Duration::from_secs(1), "shutdown under a flood took {took:?}");
    // Joined before the shutdown returned: gone from /proc at once.
    assert_eq!(udp_threads(), before, "every UDP thread ended with the shutdown");
    // The server's port is free again at once.
    UdpSocket::bind(server).expect("the server link's port is free after shutdown");
}
