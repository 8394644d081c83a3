//! UDP links. The server binds, treats every peer it hears as its own routing link, answers all of
//! them (not only the last one heard) and forgets peers idle longer than the peer timeout. The
//! client sends to one address and takes whatever comes back. One datagram = whole frames.
//!
//! Isolation: the server's peer table is bounded ([`MAX_UDP_PEERS`]); every peer has its own input
//! queue and its own quota ([`PEER_QUEUE_LEN`]) in the shared output queue, so a crowd of fake or
//! flooding peers costs the real one nothing.
//!
//! Speed: where the router has its UDP thread ([`crate::datagram_thread`]), each link receives on
//! a thread of its own ([`udp_receiver`], blocking recvmmsg); otherwise on its task. Datagrams
//! are received in batches (both server and client), routed where they are received (no hop
//! through the router task's queues, one clock read per batch) and frames for UDP peers leave
//! from their socket at once ([`LinkSink::Datagram`]); the link's task sends only what would
//! have blocked.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use std::io::ErrorKind;

use tokio::io::unix::AsyncFdReadyGuard;
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::batch::{self, DatagramBatch};
#[cfg(target_os = "linux")]
use super::udp_receiver;
use super::DatagramSocket;
use crate::{
    DatagramNotes, LinkId, LinkInput, LinkOptions, LinkSink, Outbound, RouterClosed, RouterHandle,
    LINK_QUEUE_LEN,
};
#[cfg(target_os = "linux")]
use std::ops::ControlFlow;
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

/// Batches taken from the socket per wake-up before the outbound queue and the expiry timer get
/// their turn (a flooding socket does not starve them).
const BATCHES_PER_WAKE: usize = 4;

/// The server's peer table and what it needs to admit a new peer.
struct Server {
    socket: Arc<DatagramSocket>,
    options: LinkOptions,
    router: RouterHandle,
    /// The shared output queue (frames that would have blocked the socket).
    tx: mpsc::Sender<Outbound>,
    peers: HashMap<SocketAddr, Peer>,
    /// Each peer's address by its routing link (the output queue's frames carry the link).
    addresses: Addresses,
    refused: u64,
}

/// The server's peers' addresses by routing link, shared with the task that sends its queue.
type Addresses = Arc<Mutex<HashMap<LinkId, SocketAddr>>>;

/// The address map (a poisoned lock still holds a usable map).
fn lock(addresses: &Addresses) -> std::sync::MutexGuard<'_, HashMap<LinkId, SocketAddr>> {
    addresses.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Server {
    /// A server with no peer yet, and the receiving end of its output queue.
    fn new(
        socket: Arc<DatagramSocket>,
        options: LinkOptions,
        router: RouterHandle,
    ) -> (Server, mpsc::Receiver<Outbound>) {
        let (tx, outbound) = mpsc::channel(MAX_UDP_PEERS * PEER_QUEUE_LEN);
        let server = Server {
            socket,
            options,
            router,
            tx,
            peers: HashMap::new(),
            addresses: Addresses::default(),
            refused: 0,
        };
        (server, outbound)
    }

    /// Makes sure `peer` has a routing link (evicting the peer silent longest if the table is
    /// full and one may go); false if the datagram must be dropped.
    async fn admit(&mut self, peer: SocketAddr, now: Instant) -> Result<bool, RouterClosed> {
        if self.peers.contains_key(&peer) {
            return Ok(true);
        }
        if self.peers.len() >= MAX_UDP_PEERS {
            let Some(old) = evictable(&self.peers, now) else {
                self.refused += 1;
                if self.refused.is_power_of_two() {
                    let refused = self.refused;
                    tracing::warn!(link = %self.options.name, %peer, refused, "udp peer table full, datagram dropped");
                }
                return Ok(false);
            };
            tracing::info!(link = %self.options.name, peer = %old, "udp peer evicted for a new one");
            self.forget(old).await;
        }
        let name = format!("{}/{peer}", self.options.name);
        let peer_options = LinkOptions { name, ..self.options.clone() };
        let in_flight = Arc::new(AtomicUsize::new(0));
        let queue = LinkSink::Tagged { tx: self.tx.clone(), in_flight, quota: PEER_QUEUE_LEN };
        let sink = LinkSink::Datagram { socket: self.socket.clone(), peer, queue: Box::new(queue) };
        let input = self.router.attach(peer_options, sink).await?;
        tracing::info!(link = %self.options.name, %peer, "udp peer joined");
        lock(&self.addresses).insert(input.link(), peer);
        self.peers.insert(peer, Peer { input, heard: now });
        Ok(true)
    }

    /// Removes a peer and its routing link.
    async fn forget(&mut self, peer: SocketAddr) {
        if let Some(gone) = self.peers.remove(&peer) {
            lock(&self.addresses).remove(&gone.input.link());
            self.router.detach(gone.input.link()).await;
        }
    }

    /// Admits the senders of, and routes, every datagram of the last receive (the clock read
    /// once for the batch).
    async fn route(&mut self, batch: &DatagramBatch) -> Result<(), RouterClosed> {
        let now = Instant::now();
        for (datagram, peer, notes) in batch.datagrams() {
            if !self.route_known(now, peer, datagram, notes)? && self.admit(peer, now).await? {
                self.route_known(now, peer, datagram, notes)?;
            }
        }
        Ok(())
    }

    /// Routes a datagram from a peer that has its routing link; false if it has none yet.
    fn route_known(
        &mut self,
        now: Instant,
        peer: SocketAddr,
        datagram: &[u8],
        notes: DatagramNotes,
    ) -> Result<bool, RouterClosed> {
        let Some(entry) = self.peers.get_mut(&peer) else { return Ok(false) };
        entry.heard = now;
        entry.input.route_datagram(now, datagram, notes)?;
        Ok(true)
    }

    /// The peers silent longer than `timeout`.
    fn idle(&self, now: Instant, timeout: Duration) -> Vec<SocketAddr> {
        self.peers
            .iter()
            .filter(|(_, p)| now.saturating_duration_since(p.heard) > timeout)
            .map(|(peer, _)| *peer)
            .collect()
    }

    /// Forgets the peers silent longer than `timeout`.
    async fn expire(&mut self, now: Instant, timeout: Duration) {
        for peer in self.idle(now, timeout) {
            tracing::info!(link = %self.options.name, %peer, "udp peer expired");
            self.forget(peer).await;
        }
    }
}

/// Runs the server on a bound socket until the router stops.
pub async fn run_server(
    socket: Arc<DatagramSocket>,
    options: LinkOptions,
    peer_timeout: Duration,
    router: RouterHandle,
) {
    let (mut server, mut outbound) = Server::new(socket.clone(), options, router);
    let mut batch = DatagramBatch::new();
    let mut expiry = tokio::time::interval(EXPIRY_CHECK);
    loop {
        tokio::select! {
            ready = socket.readable() => {
                let Ok(mut ready) = ready else { return };
                for _ in 0..BATCHES_PER_WAKE {
                    let Some(drained) = receive_batch(&mut ready, &mut batch, &server.options.name)
                    else {
                        break;
                    };
                    if server.route(&batch).await.is_err() {
                        return;
                    }
                    if drained {
                        break;
                    }
                }
            }
            Some(out) = outbound.recv() => {
                send_queued(&socket, &server.addresses, out, &server.options.name).await;
            }
            _ = expiry.tick() => server.expire(Instant::now(), peer_timeout).await,
        }
    }
}

/// Sends one frame of the server's output queue to its peer (if the peer is still known).
async fn send_queued(socket: &DatagramSocket, addresses: &Addresses, out: Outbound, link: &str) {
    out.done();
    let peer = lock(addresses).get(&out.link).copied();
    if let Some(peer) = peer {
        if let Err(e) = socket.send_to(&out.frame, peer).await {
            tracing::debug!(link, %peer, "udp send failed: {e}");
        }
    }
}

/// Starts the server's receive thread ([`udp_receiver`]: it admits peers and routes) and returns
/// the task that sends the output queue and, dropped, stops the thread. An error if the thread
/// cannot be made.
#[cfg(target_os = "linux")]
pub fn start_server_receiving_on_thread(
    socket: Arc<DatagramSocket>,
    options: LinkOptions,
    peer_timeout: Duration,
    router: RouterHandle,
) -> std::io::Result<impl std::future::Future<Output = ()> + Send + 'static> {
    let name = options.name.clone();
    let runtime = router.datagram_runtime();
    let (server, mut outbound) = Server::new(socket.clone(), options, router);
    let addresses = server.addresses.clone();
    let receiving =
        ServerThread { server, runtime, peer_timeout, next_expiry: Instant::now() + EXPIRY_CHECK };
    let stop = udp_receiver::spawn(name.clone(), socket.clone(), receiving)?;
    Ok(async move {
        let _stop = stop;
        while let Some(out) = outbound.recv().await {
            send_queued(&socket, &addresses, out, &name).await;
        }
    })
}

/// The server's receive thread's state (the peer table is the thread's alone).
#[cfg(target_os = "linux")]
struct ServerThread {
    server: Server,
    /// Where admitting and forgetting a peer (a request to the router) is waited for.
    runtime: tokio::runtime::Handle,
    peer_timeout: Duration,
    next_expiry: Instant,
}

#[cfg(target_os = "linux")]
impl udp_receiver::Receive for ServerThread {
    fn datagrams(&mut self, batch: &DatagramBatch, now: Instant) -> ControlFlow<()> {
        let server = &mut self.server;
        for (datagram, peer, notes) in batch.datagrams() {
            let routed = match server.route_known(now, peer, datagram, notes) {
                Ok(false) => match self.runtime.block_on(server.admit(peer, now)) {
                    Ok(true) => server.route_known(now, peer, datagram, notes),
                    other => other,
                },
                known => known,
            };
            if routed.is_err() {
                return ControlFlow::Break(());
            }
        }
        ControlFlow::Continue(())
    }

    fn tick(&mut self, now: Instant) -> ControlFlow<()> {
        if now < self.next_expiry {
            return ControlFlow::Continue(());
        }
        self.next_expiry = now + EXPIRY_CHECK;
        self.runtime.block_on(self.server.expire(now, self.peer_timeout));
        // Once per expiry check (not per receive): a routed datagram finds a stopped router
        // itself, and the router's shutdown stops this thread directly (StopReceiving).
        if self.server.router.is_closed() {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

/// One receive into `batch`: `Some(drained)`, or `None` if there was nothing to read or an error
/// (logged, not fatal: ICMP errors from earlier sends, such as a refused send while nobody
/// listened yet, surface here).
fn receive_batch(
    ready: &mut AsyncFdReadyGuard<'_, std::net::UdpSocket>,
    batch: &mut DatagramBatch,
    link: &str,
) -> Option<bool> {
    match batch::receive(ready, batch) {
        Ok(drained) => Some(drained),
        Err(e) if e.kind() == ErrorKind::WouldBlock => None,
        Err(e) => {
            tracing::debug!(link, "udp receive error: {e}");
            None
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

/// Attaches the client to the router (before its task runs, so that nothing routed to it after
/// `link::start` returns is lost to a task that has not been scheduled yet) and returns the task
/// that runs it on its bound socket until the router stops; None if the router has stopped.
pub async fn attach_client(
    socket: Arc<DatagramSocket>,
    remote: SocketAddr,
    options: LinkOptions,
    router: RouterHandle,
) -> Option<std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send + 'static>>> {
    let (tx, outbound) = mpsc::channel(LINK_QUEUE_LEN);
    let name = options.name.clone();
    let queue = Box::new(LinkSink::Frames(tx));
    let sink = LinkSink::Datagram { socket: socket.clone(), peer: remote, queue };
    let input = router.attach(options, sink).await.ok()?;
    #[cfg(target_os = "linux")]
    if socket.receives_on_thread() {
        let receiving = ClientThread { input, name: name.clone() };
        let stop = match udp_receiver::spawn(name.clone(), socket.clone(), receiving) {
            Ok(stop) => stop,
            Err(e) => {
                tracing::error!(link = %name, "no udp receive thread ({e}): the link receives nothing");
                return None;
            }
        };
        return Some(Box::pin(send_client_queue(socket, remote, name, outbound, stop)));
    }
    Some(Box::pin(run_client_on_task(socket, remote, name, input, outbound)))
}

/// Sends the client's queue until the router stops; dropped, stops the receive thread.
#[cfg(target_os = "linux")]
async fn send_client_queue(
    socket: Arc<DatagramSocket>,
    remote: SocketAddr,
    name: String,
    mut outbound: mpsc::Receiver<Arc<[u8]>>,
    _stop: udp_receiver::StopReceiving,
) {
    while let Some(frame) = outbound.recv().await {
        if let Err(e) = socket.send_to(&frame, remote).await {
            tracing::debug!(link = %name, %remote, "udp send failed: {e}");
        }
    }
}

/// The client's receive thread's state.
#[cfg(target_os = "linux")]
struct ClientThread {
    input: LinkInput,
    name: String,
}

#[cfg(target_os = "linux")]
impl udp_receiver::Receive for ClientThread {
    fn datagrams(&mut self, batch: &DatagramBatch, now: Instant) -> ControlFlow<()> {
        for (datagram, _, notes) in batch.datagrams() {
            if self.input.route_datagram(now, datagram, notes).is_err() {
                tracing::debug!(link = %self.name, "router stopped: udp receive thread ends");
                return ControlFlow::Break(());
            }
        }
        ControlFlow::Continue(())
    }

    fn tick(&mut self, _now: Instant) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Runs an attached client on this task (receives included) until the router stops.
async fn run_client_on_task(
    socket: Arc<DatagramSocket>,
    remote: SocketAddr,
    name: String,
    input: LinkInput,
    mut outbound: mpsc::Receiver<Arc<[u8]>>,
) {
    let mut batch = DatagramBatch::new();
    loop {
        tokio::select! {
            ready = socket.readable() => {
                let Ok(mut ready) = ready else { return };
                for _ in 0..BATCHES_PER_WAKE {
                    let Some(drained) = receive_batch(&mut ready, &mut batch, &name) else { break };
                    let now = Instant::now();
                    for (datagram, _, notes) in batch.datagrams() {
                        if input.route_datagram(now, datagram, notes).is_err() {
                            return;
                        }
                    }
                    if drained {
                        break;
                    }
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
