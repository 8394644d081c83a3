//! The router service with real UDP links on 127.0.0.1: a server answers every peer it heard (not
//! only the last) and forgets silent ones; a client sends to its remote and takes replies. On
//! tokio's paused clock: a loopback datagram is readable once `send` returns, and the clock only
//! moves when every task is idle, so waits are virtual and bounded.

use std::time::Duration;

use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::{Router, RouterHandle, RouterOptions, ServiceOptions};
use propsonar_tests::{
    distance, eventually, free_udp_port, heartbeat, loopback, next_frame as next, TIMEOUT,
};
use tokio::net::UdpSocket;
use tokio::time::timeout;

fn router() -> Router {
    Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    })
}

async fn recv(socket: &UdpSocket) -> Vec<u8> {
    let mut buf = vec![0u8; 2048];
    match timeout(TIMEOUT, socket.recv(&mut buf)).await {
        Ok(Ok(n)) => buf[..n].to_vec(),
        Ok(Err(e)) => panic!("udp receive failed: {e}"),
        Err(_) => panic!("no datagram within {TIMEOUT:?}"),
    }
}

async fn silent(socket: &UdpSocket, wait: Duration) -> bool {
    let mut buf = vec![0u8; 2048];
    timeout(wait, socket.recv(&mut buf)).await.is_err()
}

async fn peer(server_port: u16) -> UdpSocket {
    let socket = UdpSocket::bind("127.0.0.1:0").await.expect("bind a loopback port");
    socket.connect(loopback(server_port)).await.expect("set the default destination");
    socket
}

async fn links_named(handle: &RouterHandle, prefix: &str) -> usize {
    handle
        .counters()
        .await
        .expect("router runs")
        .iter()
        .filter(|r| r.name.starts_with(prefix))
        .count()
}

#[tokio::test(start_paused = true)]
async fn udp_server_answers_every_peer_it_heard() {
    let router = router();
    let port = free_udp_port();
    let spec = LinkSpec::UdpServer { bind: loopback(port) };
    let mut config = LinkConfig::new(spec);
    config.name = "gcs".into();
    link::start(config, router.handle()).await.expect("bind the server");
    let mut sensor = router.add_internal_link("sensor").await.expect("router runs");

    let peers = [peer(port).await, peer(port).await, peer(port).await];
    for (i, socket) in peers.iter().enumerate() {
        let beat = heartbeat(0, (255, 190 + i as u8));
        socket.send(&beat).await.expect("loopback send");
        assert_eq!(next(&mut sensor).await, beat);
    }
    // Each peer also heard the others' heartbeats: skip those.
    for socket in &peers {
        for _ in 0..peers.len() * 4 {
            if silent(socket, Duration::from_millis(100)).await {
                break;
            }
        }
    }
    // One frame from the sensor: every peer gets it, not only the last one heard.
    let frame = distance(1, (1, 158), 123);
    sensor.tx.send(frame.clone()).await.expect("router takes frames");
    for socket in &peers {
        assert_eq!(recv(socket).await, frame);
    }
    // A frame from one peer goes to the other peers and the sensor, never back to its sender.
    let from_first = distance(2, (255, 190), 7);
    peers[0].send(&from_first).await.expect("loopback send");
    assert_eq!(recv(&peers[1]).await, from_first);
    assert_eq!(recv(&peers[2]).await, from_first);
    assert_eq!(next(&mut sensor).await, from_first);
    assert!(silent(&peers[0], Duration::from_millis(200)).await);
    assert_eq!(links_named(&router.handle(), "gcs/").await, 3);
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn udp_server_forgets_silent_peers() {
    let router = router();
    let port = free_udp_port();
    let mut config = LinkConfig::new(LinkSpec::UdpServer { bind: loopback(port) });
    config.name = "gcs".into();
    config.peer_timeout = Duration::from_millis(300);
    link::start(config, router.handle()).await.expect("bind the server");
    let mut sensor = router.add_internal_link("sensor").await.expect("router runs");
    let socket = peer(port).await;
    socket.send(&heartbeat(0, (255, 190))).await.expect("loopback send");
    next(&mut sensor).await;
    assert_eq!(links_named(&router.handle(), "gcs/").await, 1);
    // Expiry runs once a second: within about 1.3 s the silent peer is gone.
    let handle = router.handle();
    eventually("the silent peer expired", || async { links_named(&handle, "gcs/").await == 0 })
        .await;
    sensor.tx.send(distance(0, (1, 158), 1)).await.expect("router takes frames");
    assert!(silent(&socket, Duration::from_millis(200)).await);
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn udp_client_sends_to_its_remote_and_takes_replies() {
    let router = router();
    let gcs = UdpSocket::bind("127.0.0.1:0").await.expect("bind a loopback port");
    let remote = gcs.local_addr().expect("bound");
    link::start(LinkConfig::new(LinkSpec::UdpClient { remote }), router.handle())
        .await
        .expect("open the client");
    let mut sensor = router.add_internal_link("sensor").await.expect("router runs");
    let frame = distance(0, (1, 158), 55);
    sensor.tx.send(frame.clone()).await.expect("router takes frames");
    let mut buf = vec![0u8; 2048];
    let (n, router_addr) = timeout(TIMEOUT, gcs.recv_from(&mut buf))
        .await
        .expect("datagram within the timeout")
        .expect("udp receive");
    assert_eq!(&buf[..n], &frame[..]);
    let reply = heartbeat(0, (255, 190));
    gcs.send_to(&reply, router_addr).await.expect("loopback send");
    assert_eq!(next(&mut sensor).await, reply);
    router.shutdown().await;
}
