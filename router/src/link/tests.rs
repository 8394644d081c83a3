//! UDP server links under hostile load, on tokio's paused clock (a loopback datagram is readable
//! once `send` returns; the clock moves only when every task is idle, so the waits below are
//! virtual and bounded): a 16 KB burst of 0xFE from one peer does not hold back another link's
//! frame (the scanner's work for it is bounded in `crate::tests`), and 2000 fake peers cost the
//! real ground station none of its frames.

use std::net::SocketAddr;
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::time::timeout;

use super::{start, LinkConfig, LinkSpec, MAX_UDP_PEERS};
use crate::service_tests::heartbeat;
use crate::{Router, RouterHandle, RouterOptions, ServiceOptions};

/// How long a frame may take through the router here (virtual time: issue 12's bound).
const LATENCY_BOUND: Duration = Duration::from_millis(10);
/// Bytes of 0xFE in the burst and the datagrams it comes in.
const BURST_LEN: usize = 16 * 1024;
const BURST_DATAGRAM_LEN: usize = 4096;
/// Fake peers, and the real frames sent among them (issue 12: 11 of 200 were lost).
const FAKE_PEERS: usize = 2000;
const REAL_FRAMES: u8 = 200;

const AUTOPILOT: (u8, u8) = (1, 1);
const GCS: (u8, u8) = (255, 190);

fn free_port() -> SocketAddr {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind a loopback port");
    socket.local_addr().expect("bound")
}

/// A router with two UDP server links, "radio" and "gcs"; returns it and their addresses.
async fn two_servers() -> (Router, SocketAddr, SocketAddr) {
    let router = Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    });
    let (radio, gcs) = (free_port(), free_port());
    for (name, bind) in [("radio", radio), ("gcs", gcs)] {
        let mut config = LinkConfig::new(LinkSpec::UdpServer { bind });
        config.name = name.into();
        start(config, router.handle()).await.expect("bind a server link");
    }
    (router, radio, gcs)
}

async fn peer_of(server: SocketAddr) -> UdpSocket {
    let socket = UdpSocket::bind("127.0.0.1:0").await.expect("bind a loopback port");
    socket.connect(server).await.expect("set the default destination");
    socket
}

/// The next datagram from system `sysid` on `socket` within `within` (others are skipped).
async fn next_from(socket: &UdpSocket, sysid: u8, within: Duration) -> Option<Vec<u8>> {
    let mut buf = vec![0u8; 2048];
    timeout(within, async {
        loop {
            let n = socket.recv(&mut buf).await.ok()?;
            if buf.get(5) == Some(&sysid) {
                return Some(buf[..n].to_vec());
            }
        }
    })
    .await
    .ok()
    .flatten()
}

/// Waits (virtual time) until the router has a link whose name starts with `prefix`.
async fn attached(handle: &RouterHandle, prefix: &str) {
    for _ in 0..100 {
        if !counters_of(handle, prefix).await.is_empty() {
            return;
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    panic!("no link {prefix}* attached");
}

/// The autopilot on "radio" and the GCS on "gcs" introduce themselves to each other.
async fn autopilot_and_gcs(
    handle: &RouterHandle,
    radio: SocketAddr,
    gcs: SocketAddr,
) -> (UdpSocket, UdpSocket) {
    let (autopilot, ground) = (peer_of(radio).await, peer_of(gcs).await);
    autopilot.send(&heartbeat(0, AUTOPILOT.0, AUTOPILOT.1)).await.expect("send");
    attached(handle, "radio/").await;
    ground.send(&heartbeat(0, GCS.0, GCS.1)).await.expect("send");
    assert!(next_from(&autopilot, GCS.0, LATENCY_BOUND).await.is_some(), "GCS heard");
    autopilot.send(&heartbeat(0, AUTOPILOT.0, AUTOPILOT.1)).await.expect("send");
    assert!(next_from(&ground, AUTOPILOT.0, LATENCY_BOUND).await.is_some(), "autopilot heard");
    (autopilot, ground)
}

async fn counters_of(handle: &RouterHandle, prefix: &str) -> Vec<crate::LinkCounters> {
    let report = handle.counters().await.expect("router runs");
    report.into_iter().filter(|r| r.name.starts_with(prefix)).map(|r| r.counters).collect()
}

#[tokio::test(start_paused = true)]
async fn a_16_kb_burst_of_0xfe_from_one_peer_does_not_delay_another_links_frame() {
    let (router, radio, gcs) = two_servers().await;
    let handle = router.handle();
    let (autopilot, ground) = autopilot_and_gcs(&handle, radio, gcs).await;
    let noisy = peer_of(radio).await;
    for datagram in vec![0xFE; BURST_LEN].chunks(BURST_DATAGRAM_LEN) {
        noisy.send(datagram).await.expect("send");
    }
    let beat = heartbeat(1, AUTOPILOT.0, AUTOPILOT.1);
    autopilot.send(&beat).await.expect("send");
    assert_eq!(next_from(&ground, AUTOPILOT.0, LATENCY_BOUND).await, Some(beat));
    let beat = heartbeat(1, GCS.0, GCS.1);
    ground.send(&beat).await.expect("send");
    assert_eq!(next_from(&autopilot, GCS.0, LATENCY_BOUND).await, Some(beat));
    // The burst cost the noisy peer's own link only: all of it garbage, no frame made up.
    let noisy_name = format!("radio/{}", noisy.local_addr().expect("bound"));
    let noisy_counters = counters_of(&handle, &noisy_name).await;
    let garbage: Vec<(u64, u64)> =
        noisy_counters.iter().map(|c| (c.rx_frames, c.garbage_bytes)).collect();
    assert_eq!(garbage, vec![(0, BURST_LEN as u64)]);
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn two_thousand_fake_udp_peers_cost_the_real_ground_station_no_frame() {
    let (router, radio, gcs) = two_servers().await;
    let handle = router.handle();
    let (autopilot, ground) = autopilot_and_gcs(&handle, radio, gcs).await;
    // Plain sockets that never read: their answers pile up unread, as a flooder's would.
    let fakes: Vec<std::net::UdpSocket> = (0..FAKE_PEERS)
        .map(|_| std::net::UdpSocket::bind("127.0.0.1:0").expect("bind a fake peer"))
        .collect();
    let per_frame = FAKE_PEERS / usize::from(REAL_FRAMES);
    let mut fakes = fakes.iter().enumerate();
    let mut got = Vec::new();
    for seq in 0..REAL_FRAMES {
        for (i, fake) in fakes.by_ref().take(per_frame) {
            // Claiming to be systems of their own (2..=251), so their frames are routed too.
            let beat = heartbeat(i as u8, 2 + (i % 250) as u8, 1);
            fake.send_to(&beat, gcs).expect("send");
        }
        autopilot.send(&heartbeat(seq, AUTOPILOT.0, AUTOPILOT.1)).await.expect("send");
        let frame = next_from(&ground, AUTOPILOT.0, LATENCY_BOUND).await;
        got.push(frame.and_then(|f| f.get(4).copied()));
    }
    let expected: Vec<Option<u8>> = (0..REAL_FRAMES).map(Some).collect();
    assert_eq!(got, expected, "every autopilot frame reached the GCS, in order");
    let gcs_links = counters_of(&handle, "gcs/").await;
    assert!(gcs_links.len() <= MAX_UDP_PEERS, "{} peers admitted", gcs_links.len());
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn a_datagram_longer_than_the_receive_buffer_is_counted_as_truncated_not_parsed_whole() {
    let (router, radio, gcs) = two_servers().await;
    let handle = router.handle();
    let (autopilot, ground) = autopilot_and_gcs(&handle, radio, gcs).await;
    // A frame inside the kept part, one beyond it: only the first can be routed.
    let long = 2 * super::batch::DATAGRAM_LEN;
    let mut datagram = heartbeat(7, AUTOPILOT.0, AUTOPILOT.1);
    datagram.resize(long - 100, 0);
    datagram.extend(heartbeat(8, AUTOPILOT.0, AUTOPILOT.1));
    autopilot.send(&datagram).await.expect("send");
    let first = next_from(&ground, AUTOPILOT.0, LATENCY_BOUND).await;
    assert_eq!(first.and_then(|f| f.get(4).copied()), Some(7));
    let beat = heartbeat(9, AUTOPILOT.0, AUTOPILOT.1);
    autopilot.send(&beat).await.expect("send");
    assert_eq!(next_from(&ground, AUTOPILOT.0, LATENCY_BOUND).await, Some(beat), "not seq 8");
    let radio_links = counters_of(&handle, "radio/").await;
    let truncated: Vec<u64> = radio_links.iter().map(|c| c.rx_truncated).collect();
    assert_eq!(truncated, vec![1], "{radio_links:?}");
    // The bytes kept of it: garbage but for the first frame, the cut tail not even that.
    let frame_len = heartbeat(7, AUTOPILOT.0, AUTOPILOT.1).len();
    let kept = (super::batch::DATAGRAM_LEN - frame_len) as u64;
    assert_eq!(radio_links[0].garbage_bytes, kept);
    assert!(radio_links[0].to_string().contains("truncated 1"), "{}", radio_links[0]);
    router.shutdown().await;
}
