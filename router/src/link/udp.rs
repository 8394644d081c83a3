//! UDP links. The server binds, treats every peer it hears as its own routing link, answers all of
//! them (not only the last one heard) and forgets peers idle longer than the peer timeout. The
//! client sends to one address and takes whatever comes back. One datagram = whole frames.
//!
//! Isolation: the server's peer table is bounded ([`MAX_UDP_PEERS`]); every peer has its own input
//! queue and its own quota ([`PEER_QUEUE_LEN`]) in the shared output queue, so a crowd of fake or
//! flooding peers costs the real one nothing.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::{LinkId, LinkInput, LinkOptions, LinkSink, RouterHandle, LINK_QUEUE_LEN};

/// Largest UDP payload (IPv4); MAVLink datagrams are far smaller, but never truncate.
const DATAGRAM_BUF_LEN: usize = 65_536;
/// How often idle peers are looked for.
const EXPIRY_CHECK: Duration = Duration::from_secs(1);
/// Peers one UDP server routes for at once; a new peer beyond this replaces the one silent
/// longest, if that one has been silent for [`PEER_EVICT_IDLE`].
pub const MAX_UDP_PEERS: usize = 64;
/// Frames one peer may have queued in the server's output queue.
pub const PEER_QUEUE_LEN: usize = 256;
/// A peer silent this long may give its place to a new one when the table is full.
const PEER_EVICT_IDLE: Duration = Duration::from_secs(2);

/// One peer of the server.
#[derive(Debug)]
struct Peer {
    input: LinkInput,
    heard: Instant,
}

/// Runs the server on a bound socket until the router stops.
pub async fn run_server(
    socket: UdpSocket,
    options: LinkOptions,
    peer_timeout: Duration,
    router: RouterHandle,
) {
    let (tx, mut outbound) = mpsc::channel(MAX_UDP_PEERS * PEER_QUEUE_LEN);
    let mut peers: HashMap<SocketAddr, Peer> = HashMap::new();
    let mut addresses: HashMap<LinkId, SocketAddr> = HashMap::new();
    let mut refused: u64 = 0;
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
                let now = Instant::now();
                if !peers.contains_key(&peer) {
                    if peers.len() >= MAX_UDP_PEERS {
                        match evictable(&peers, now) {
                            Some(old) => {
                                if let Some(gone) = peers.remove(&old) {
                                    addresses.remove(&gone.input.link());
                                    tracing::info!(link = %options.name, peer = %old, "udp peer evicted for a new one");
                                    router.detach(gone.input.link()).await;
                                }
                            }
                            None => {
                                refused += 1;
                                if refused.is_power_of_two() {
                                    tracing::warn!(link = %options.name, %peer, refused, "udp peer table full, datagram dropped");
                                }
                                continue;
                            }
                        }
                    }
                    let peer_options = LinkOptions { name: format!("{}/{peer}", options.name), ..options.clone() };
                    let sink = LinkSink::Tagged { tx: tx.clone(), in_flight: Arc::new(AtomicUsize::new(0)), quota: PEER_QUEUE_LEN };
                    let Ok(input) = router.attach(peer_options, sink).await else { return };
                    tracing::info!(link = %options.name, %peer, "udp peer joined");
                    addresses.insert(input.link(), peer);
                    peers.insert(peer, Peer { input, heard: now });
                }
                let Some(entry) = peers.get_mut(&peer) else { continue };
                entry.heard = now;
                if entry.input.offer(buf[..n].to_vec(), true).is_err() {
                    return;
                }
            }
            Some(out) = outbound.recv() => {
                out.done();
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
                    .filter(|(_, p)| now.saturating_duration_since(p.heard) > peer_timeout)
                    .map(|(peer, _)| *peer)
                    .collect();
                for peer in idle {
                    if let Some(gone) = peers.remove(&peer) {
                        addresses.remove(&gone.input.link());
                        tracing::info!(link = %options.name, %peer, "udp peer expired");
                        router.detach(gone.input.link()).await;
                    }
                }
            }
        }
    }
}

/// The peer silent longest, if it has been silent for at least [`PEER_EVICT_IDLE`].
fn evictable(peers: &HashMap<SocketAddr, Peer>, now: Instant) -> Option<SocketAddr> {
    peers
        .iter()
        .min_by_key(|(_, p)| p.heard)
        .filter(|(_, p)| now.saturating_duration_since(p.heard) >= PEER_EVICT_IDLE)
        .map(|(addr, _)| *addr)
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
    let Ok(input) = router.attach(options, LinkSink::Frames(tx)).await else { return };
    let mut buf = vec![0u8; DATAGRAM_BUF_LEN];
    loop {
        tokio::select! {
            received = socket.recv_from(&mut buf) => {
                match received {
                    Ok((n, _)) => {
                        if input.offer(buf[..n].to_vec(), true).is_err() {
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
