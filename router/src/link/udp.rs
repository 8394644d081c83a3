//! UDP links. The server binds, treats every peer it hears as its own routing link, answers all of
//! them (not only the last one heard) and forgets peers idle longer than the peer timeout. The
//! client sends to one address and takes whatever comes back. One datagram = whole frames.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::{LinkId, LinkOptions, LinkSink, RouterHandle, LINK_QUEUE_LEN};

/// Largest UDP payload (IPv4); MAVLink datagrams are far smaller, but never truncate.
const DATAGRAM_BUF_LEN: usize = 65_536;
/// How often idle peers are looked for.
const EXPIRY_CHECK: Duration = Duration::from_secs(1);

/// Runs the server on a bound socket until the router stops.
pub async fn run_server(
    socket: UdpSocket,
    options: LinkOptions,
    peer_timeout: Duration,
    router: RouterHandle,
) {
    let (tx, mut outbound) = mpsc::channel(LINK_QUEUE_LEN);
    let mut peers: HashMap<SocketAddr, (LinkId, Instant)> = HashMap::new();
    let mut addresses: HashMap<LinkId, SocketAddr> = HashMap::new();
    let mut buf = vec![0u8; DATAGRAM_BUF_LEN];
    let mut expiry = tokio::time::interval(EXPIRY_CHECK);
    loop {
        tokio::select! {
            received = socket.recv_from(&mut buf) => {
                let (n, peer) = match received {
                    Ok(r) => r,
                    // ICMP errors from earlier sends surface here on some systems: not fatal.
                    Err(e) => { tracing::debug!(link = %options.name, "udp receive error: {e}"); continue; }
                };
                let link = match peers.get_mut(&peer) {
                    Some((link, heard)) => { *heard = Instant::now(); *link }
                    None => {
                        let peer_options = LinkOptions { name: format!("{}/{peer}", options.name), ..options.clone() };
                        let Ok(link) = router.attach(peer_options, LinkSink::Tagged(tx.clone())).await else { return };
                        tracing::info!(link = %options.name, %peer, "udp peer joined");
                        peers.insert(peer, (link, Instant::now()));
                        addresses.insert(link, peer);
                        link
                    }
                };
                if router.bytes(link, buf[..n].to_vec(), true).await.is_err() {
                    return;
                }
            }
            Some(out) = outbound.recv() => {
                if let Some(peer) = addresses.get(&out.link) {
                    if let Err(e) = socket.send_to(&out.frame, peer).await {
                        tracing::debug!(link = %options.name, %peer, "udp send failed: {e}");
                    }
                }
            }
            _ = expiry.tick() => {
                let now = Instant::now();
                let idle: Vec<SocketAddr> = peers
                    .iter()
                    .filter(|(_, (_, heard))| now.duration_since(*heard) > peer_timeout)
                    .map(|(peer, _)| *peer)
                    .collect();
                for peer in idle {
                    if let Some((link, _)) = peers.remove(&peer) {
                        addresses.remove(&link);
                        tracing::info!(link = %options.name, %peer, "udp peer expired");
                        router.detach(link).await;
                    }
                }
            }
        }
    }
}

/// Runs the client on a bound socket until the router stops.
pub async fn run_client(
    socket: UdpSocket,
    remote: SocketAddr,
    options: LinkOptions,
    router: RouterHandle,
) {
    let (tx, mut outbound) = mpsc::channel(LINK_QUEUE_LEN);
    let name = options.name.clone();
    let Ok(link) = router.attach(options, LinkSink::Frames(tx)).await else { return };
    let mut buf = vec![0u8; DATAGRAM_BUF_LEN];
    loop {
        tokio::select! {
            received = socket.recv_from(&mut buf) => {
                match received {
                    Ok((n, _)) => {
                        if router.bytes(link, buf[..n].to_vec(), true).await.is_err() {
                            return;
                        }
                    }
                    // A refused earlier send (nobody listening yet) is reported here: keep going.
                    Err(e) => tracing::debug!(link = %name, "udp receive error: {e}"),
                }
            }
            frame = outbound.recv() => {
                let Some(frame) = frame else { return };
                if let Err(e) = socket.send_to(&frame, remote).await {
                    tracing::debug!(link = %name, %remote, "udp send failed: {e}");
                }
            }
        }
    }
}
