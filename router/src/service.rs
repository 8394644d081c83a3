//! The tokio side of the router: one task owns the [`RouterCore`]. Every link has its own bounded
//! input queue into it and its own bounded output queue out of it, so a flooding, slow or hostile
//! link loses its own frames (counted), never another link's. Control messages and shutdown travel
//! apart from the data, so shutdown is never stuck behind a flood. Also the [`InternalLink`]. The
//! task sleeps until the core's `poll_timeout` or the status line, whichever is first.
//!
//! Datagram links take a shorter path ([`LinkInput::route_datagrams`]): the link task routes what
//! it received itself, under the service's lock, and the frames go straight out of the
//! destination's socket ([`LinkSink::Datagram`]) unless that would block. No queue hop and no
//! wake-up of another task per frame, as mavlink-router's single loop; the link's own socket
//! buffer is its bounded input queue.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use tokio::sync::{mpsc, oneshot, watch, Notify};
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::{LinkCounters, LinkId, LinkOptions, RouterCore, RouterOptions, Transmit};
use crate::clock::Epoch;
use crate::datagram_thread::DatagramThread;
use crate::mavframe::MessageTable;
use crate::tlog::TlogWriter;

/// A frame as the router passes it around: the received bytes, shared by all destinations.
pub type RawFrame = Arc<[u8]>;

/// Control messages (attach, detach, up/down, reports) queued towards the router task.
const CONTROL_QUEUE_LEN: usize = 256;
/// Frames queued towards one link before further frames for it are dropped.
pub const LINK_QUEUE_LEN: usize = 1024;
/// Received chunks (a datagram, a read) queued from one link before its further input is dropped
/// (datagrams) or its reader waits (streams).
pub const LINK_INPUT_QUEUE_LEN: usize = 64;
/// Frames an internal component may queue towards the router.
const INTERNAL_INPUT_QUEUE_LEN: usize = 256;
/// Chunks taken from one link's input queue before the next link gets its turn.
const INPUT_BURST: usize = 4;
/// The status line when no interval is configured: effectively never (a year).
/// At shutdown, input already queued is still routed for at most this long (frames a peer handed
/// over just before, such as `listen`'s last estimate, are not lost; a flood cannot hold the
/// shutdown past issue 12's 1 s).
const FINAL_DRAIN: Duration = Duration::from_millis(250);
const NO_STATUS_PERIOD: Duration = Duration::from_secs(365 * 24 * 3600);

/// The router task has stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the router has stopped")]
pub struct RouterClosed;

/// A frame for one of the routing links a link task serves (a UDP server serves one per peer).
#[derive(Debug, Clone)]
pub struct Outbound {
    pub link: LinkId,
    pub frame: RawFrame,
    /// The peer's count of frames queued; the link task decrements it once the frame is sent.
    pub in_flight: Arc<AtomicUsize>,
}

impl Outbound {
    /// Marks the frame as taken off the shared queue (sent or given up).
    pub fn done(&self) {
        self.in_flight.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Where the router puts frames for a link.
#[derive(Debug, Clone)]
pub enum LinkSink {
    /// A task serving several routing links on one queue (UDP server); each link may have at most
    /// `quota` frames in it, so one peer cannot fill the queue for the others.
    Tagged { tx: mpsc::Sender<Outbound>, in_flight: Arc<AtomicUsize>, quota: usize },
    /// A task serving exactly this link.
    Frames(mpsc::Sender<RawFrame>),
    /// A UDP peer: frames are sent right away from `socket` to `peer` by whichever task routes
    /// them; only when the socket would block (or frames already wait) do they go to `queue`,
    /// which the link task sends once the socket is writable.
    Datagram { socket: Arc<crate::link::DatagramSocket>, peer: SocketAddr, queue: Box<LinkSink> },
}

impl LinkSink {
    /// Whether nothing this sink queued is still waiting to be sent.
    fn nothing_queued(&self) -> bool {
        match self {
            LinkSink::Tagged { in_flight, .. } => in_flight.load(Ordering::Relaxed) == 0,
            LinkSink::Frames(tx) => tx.capacity() == tx.max_capacity(),
            LinkSink::Datagram { queue, .. } => queue.nothing_queued(),
        }
    }

    /// Sends or queues without waiting; false if the link's queue (or quota) is full or closed.
    /// Only a queued frame is copied (into a [`RawFrame`] of its own).
    fn offer(&self, link: LinkId, frame: &[u8]) -> bool {
        match self {
            LinkSink::Datagram { socket, peer, queue } => {
                if queue.nothing_queued() {
                    match socket.try_send_to(frame, *peer) {
                        Ok(_) => return true,
                        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                        Err(e) => {
                            tracing::debug!(%peer, "udp send failed: {e}");
                            return false;
                        }
                    }
                }
                queue.offer(link, frame)
            }
            LinkSink::Tagged { tx, in_flight, quota } => {
                if in_flight.load(Ordering::Relaxed) >= *quota {
                    return false;
                }
                in_flight.fetch_add(1, Ordering::Relaxed);
                let out = Outbound { link, frame: frame.into(), in_flight: in_flight.clone() };
                match tx.try_send(out) {
                    Ok(()) => true,
                    Err(e) => {
                        e.into_inner().done();
                        false
                    }
                }
            }
            LinkSink::Frames(tx) => tx.try_send(frame.into()).is_ok(),
        }
    }
}

/// Name and counters of one link, as [`RouterHandle::counters`] reports them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkReport {
    pub id: LinkId,
    pub name: String,
    pub counters: LinkCounters,
}

/// What a UDP socket reported about a received datagram beside its bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DatagramNotes {
    /// It was longer than the receive buffer (MSG_TRUNC): its tail is lost.
    pub truncated: bool,
    /// Datagrams the kernel dropped on this socket since the last report (SO_RXQ_OVFL).
    pub kernel_drops: u64,
}

/// Bytes received on one link, as queued towards the router.
#[derive(Debug)]
struct Chunk {
    data: Vec<u8>,
    end_of_input: bool,
}

/// A link's own input queue into the router (from [`RouterHandle::attach`]).
#[derive(Debug, Clone)]
pub struct LinkInput {
    link: LinkId,
    tx: mpsc::Sender<Chunk>,
    /// Chunks dropped because this link's queue was full; folded into its counters by the router.
    overflow: Arc<AtomicU64>,
    wake: Arc<Notify>,
    service: SharedService,
}

impl LinkInput {
    /// The routing link this input feeds.
    pub fn link(&self) -> LinkId {
        self.link
    }

    /// Routes one received datagram right away on the caller's task (see the module comment): it
    /// is whole frames (`end_of_input`). `now` is read once per receive batch, not per datagram;
    /// `notes` are what the socket said beside the bytes. Wakes the router task only when its
    /// timer must move (the dedup window got its first frame).
    pub fn route_datagram(
        &self,
        now: Instant,
        datagram: &[u8],
        notes: DatagramNotes,
    ) -> Result<(), RouterClosed> {
        let mut service = self.service.lock()?;
        let due_before = service.core.poll_timeout();
        let now = service.epoch.at(now);
        if notes.truncated {
            service.core.count_rx_truncated(self.link);
        }
        if notes.kernel_drops > 0 {
            service.core.count_rx_overflow(self.link, notes.kernel_drops);
        }
        service.core.handle_bytes(now, self.link, datagram, true);
        service.deliver_all();
        if service.core.poll_timeout() != due_before {
            self.wake.notify_one();
        }
        Ok(())
    }

    /// Queues received bytes without waiting (datagrams): if this link's queue is full the bytes
    /// are dropped and counted on this link. `end_of_input` for a whole datagram.
    pub fn offer(&self, data: Vec<u8>, end_of_input: bool) -> Result<(), RouterClosed> {
        match self.tx.try_send(Chunk { data, end_of_input }) {
            Ok(()) => {
                self.wake.notify_one();
                Ok(())
            }
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.overflow.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(mpsc::error::TrySendError::Closed(_)) => Err(RouterClosed),
        }
    }

    /// Queues received bytes, waiting for room in this link's own queue (streams: the pressure
    /// goes back to this link's peer only).
    pub async fn send(&self, data: Vec<u8>, end_of_input: bool) -> Result<(), RouterClosed> {
        self.tx.send(Chunk { data, end_of_input }).await.map_err(|_| RouterClosed)?;
        self.wake.notify_one();
        Ok(())
    }
}

#[derive(Debug)]
enum Control {
    Attach { options: Box<LinkOptions>, sink: LinkSink, reply: oneshot::Sender<LinkInput> },
    Detach(LinkId),
    SetUp(LinkId, bool),
    Report(oneshot::Sender<Vec<LinkReport>>),
}

/// A cloneable handle for link tasks and components to talk to the router task.
#[derive(Debug, Clone)]
pub struct RouterHandle {
    control: mpsc::Sender<Control>,
    /// The router's UDP thread's runtime, if it has one ([`crate::datagram_thread`]).
    datagram: Option<tokio::runtime::Handle>,
}

impl RouterHandle {
    /// The runtime datagram (UDP) links run on: the router's UDP thread, or the current runtime
    /// where there is none ([`crate::datagram_thread`]).
    pub fn datagram_runtime(&self) -> tokio::runtime::Handle {
        self.datagram.clone().unwrap_or_else(tokio::runtime::Handle::current)
    }

    /// Whether the router has its UDP thread (a multi-thread runtime), so that UDP links may also
    /// receive on threads of their own.
    pub fn has_datagram_thread(&self) -> bool {
        self.datagram.is_some()
    }

    /// Whether the router has stopped (nothing sent to it will be taken any more).
    pub fn is_closed(&self) -> bool {
        self.control.is_closed()
    }

    /// Adds a routing link whose frames go to `sink`; its received bytes go into the returned
    /// input, a queue of its own.
    pub async fn attach(
        &self,
        options: LinkOptions,
        sink: LinkSink,
    ) -> Result<LinkInput, RouterClosed> {
        let (reply, input) = oneshot::channel();
        self.send(Control::Attach { options: Box::new(options), sink, reply }).await?;
        input.await.map_err(|_| RouterClosed)
    }

    /// Removes a routing link (a UDP peer gone quiet, a TCP client gone).
    pub async fn detach(&self, link: LinkId) {
        // If the router is gone there is nothing left to detach from.
        let _ = self.send(Control::Detach(link)).await;
    }

    /// Marks a link up or down (serial port unplugged, TCP connection lost).
    pub async fn set_up(&self, link: LinkId, up: bool) {
        let _ = self.send(Control::SetUp(link, up)).await;
    }

    /// Every link's counters.
    pub async fn counters(&self) -> Result<Vec<LinkReport>, RouterClosed> {
        let (reply, report) = oneshot::channel();
        self.send(Control::Report(reply)).await?;
        report.await.map_err(|_| RouterClosed)
    }

    /// Attaches an in-process component (controller, SITL piece, heartbeat) as a local link.
    pub async fn add_internal_link(&self, name: &str) -> Result<InternalLink, RouterClosed> {
        let (out_tx, out_rx) = mpsc::channel(LINK_QUEUE_LEN);
        let options = LinkOptions { name: name.to_string(), local: true, ..LinkOptions::default() };
        let input = self.attach(options, LinkSink::Frames(out_tx)).await?;
        let id = input.link();
        let (in_tx, mut in_rx) = mpsc::channel::<Vec<u8>>(INTERNAL_INPUT_QUEUE_LEN);
        let forwarded = Arc::new(std::sync::atomic::AtomicBool::new(false));
        if let Ok(mut service) = input.service.0.lock() {
            let producer = in_tx.downgrade();
            service.handovers.push(Handover { producer, forwarded: forwarded.clone() });
        }
        let handle = self.clone();
        tokio::spawn(async move {
            while let Some(frame) = in_rx.recv().await {
                if input.send(frame, true).await.is_err() {
                    forwarded.store(true, Ordering::Release);
                    return;
                }
            }
            forwarded.store(true, Ordering::Release);
            handle.detach(id).await;
        });
        Ok(InternalLink { id, tx: in_tx, rx: out_rx })
    }

    async fn send(&self, command: Control) -> Result<(), RouterClosed> {
        self.control.send(command).await.map_err(|_| RouterClosed)
    }
}

/// An in-process peer of the router. `tx` takes whole raw MAVLink frames (one frame per `Vec`,
/// e.g. from `propsonar_dialect::frame::FrameWriter`); `rx` yields every frame routed to this
/// component, byte for byte as received. Dropping `tx` detaches the link.
#[derive(Debug)]
pub struct InternalLink {
    pub id: LinkId,
    pub tx: mpsc::Sender<Vec<u8>>,
    pub rx: mpsc::Receiver<RawFrame>,
}

/// Router-task settings beyond the routing rules.
#[derive(Debug)]
pub struct ServiceOptions {
    pub routing: RouterOptions,
    /// How often the status line (every link's counters) is logged; zero = never.
    pub status_interval: Duration,
    /// Where every received frame is logged (.tlog), if anywhere.
    pub tlog: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
}

/// The running router task.
#[derive(Debug)]
pub struct Router {
    handle: RouterHandle,
    shutdown: watch::Sender<bool>,
    task: JoinHandle<()>,
    datagram_thread: Option<DatagramThread>,
}

impl Router {
    /// Starts the router task on the current tokio runtime, and on a multi-thread runtime the UDP
    /// thread its UDP links will run on ([`crate::datagram_thread`]).
    pub fn spawn(options: ServiceOptions) -> Router {
        let (control_tx, control_rx) = mpsc::channel(CONTROL_QUEUE_LEN);
        let (shutdown, shutdown_rx) = watch::channel(false);
        let task = tokio::spawn(run(options, control_rx, shutdown_rx));
        let datagram_thread = DatagramThread::start_if_multi_thread();
        let datagram = datagram_thread.as_ref().map(|thread| thread.handle().clone());
        Router {
            handle: RouterHandle { control: control_tx, datagram },
            shutdown,
            task,
            datagram_thread,
        }
    }

    pub fn handle(&self) -> RouterHandle {
        self.handle.clone()
    }

    /// See [`RouterHandle::add_internal_link`].
    pub async fn add_internal_link(&self, name: &str) -> Result<InternalLink, RouterClosed> {
        self.handle.add_internal_link(name).await
    }

    /// Logs the final status line, flushes the tlog and stops the router task; link tasks end
    /// when they next talk to it. The router looks at the shutdown flag between any two chunks
    /// of input, so this returns within one chunk's work whatever the load.
    pub async fn shutdown(self) {
        let _ = self.shutdown.send(true);
        let _ = self.task.await;
        if let Some(thread) = self.datagram_thread {
            // The UDP links end with their thread's runtime (sockets closed when this returns).
            let _ = tokio::task::spawn_blocking(move || thread.stop()).await;
        }
    }
}

/// The router task's state, shared with the datagram links that route on their own task.
#[derive(Clone)]
struct SharedService(Arc<Mutex<Service>>);

impl std::fmt::Debug for SharedService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SharedService")
    }
}

impl SharedService {
    /// The service, unless the router has stopped (or a holder panicked).
    fn lock(&self) -> Result<MutexGuard<'_, Service>, RouterClosed> {
        let service = self.0.lock().map_err(|_| RouterClosed)?;
        if service.closed {
            return Err(RouterClosed);
        }
        Ok(service)
    }
}

/// One link's input queue, as the router task holds it.
#[derive(Debug)]
struct InputQueue {
    link: LinkId,
    rx: mpsc::Receiver<Chunk>,
    overflow: Arc<AtomicU64>,
}

/// The router task's state.
struct Service {
    core: RouterCore,
    /// By link (a handful: a B-tree finds one without hashing).
    sinks: BTreeMap<LinkId, LinkSink>,
    inputs: Vec<InputQueue>,
    /// Where the next round of input starts (round robin over `inputs`).
    next_input: usize,
    wake: Arc<Notify>,
    tlog: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
    /// Core time zero: when the task started.
    epoch: Epoch,
    /// The router task has stopped: links must stop routing.
    closed: bool,
    /// Internal links' hand-overs still under way (see [`Handover`]).
    handovers: Vec<Handover>,
}

/// An internal link's forwarding task, as the shutdown's final drain sees it: once the producer
/// has dropped every sender (`listen` after its last estimate), the frames it queued are still
/// on their way through the task, so the drain waits for the task (within [`FINAL_DRAIN`]) rather
/// than for a couple of idle rounds, which an overloaded machine can pass before the task has
/// been scheduled at all (CI lost `listen`'s last estimates that way).
#[derive(Debug)]
struct Handover {
    producer: mpsc::WeakSender<Vec<u8>>,
    /// Set by the task once it has handed everything over (or the router went away).
    forwarded: Arc<std::sync::atomic::AtomicBool>,
}

impl Service {
    /// Whether an internal link whose producer is gone still has frames on their way in.
    fn handovers_pending(&mut self) -> bool {
        self.handovers.retain(|h| !h.forwarded.load(Ordering::Acquire));
        self.handovers.iter().any(|h| h.producer.upgrade().is_none())
    }

    fn control(&mut self, command: Control, shared: &SharedService) {
        match command {
            Control::Attach { options, sink, reply } => {
                let name = options.name.clone();
                let link = self.core.add_link(*options);
                self.sinks.insert(link, sink);
                let (tx, rx) = mpsc::channel(LINK_INPUT_QUEUE_LEN);
                let overflow = Arc::new(AtomicU64::new(0));
                self.inputs.push(InputQueue { link, rx, overflow: overflow.clone() });
                tracing::info!(link = %name, id = %link, "link attached");
                let wake = self.wake.clone();
                let service = shared.clone();
                let _ = reply.send(LinkInput { link, tx, overflow, wake, service });
            }
            Control::Detach(id) => {
                // What the link handed over before it went is still routed (a link's input queue
                // holds at most LINK_INPUT_QUEUE_LEN chunks): an internal link's task detaches
                // right after handing over its last frames, which used to lose them.
                if let Some(at) = self.inputs.iter().position(|input| input.link == id) {
                    while let Ok(chunk) = self.inputs[at].rx.try_recv() {
                        self.route_chunk(id, &chunk);
                    }
                }
                tracing::info!(link = self.core.link_name(id).unwrap_or("?"), id = %id, "link detached");
                self.core.remove_link(id);
                self.sinks.remove(&id);
                self.inputs.retain(|input| input.link != id);
            }
            Control::SetUp(id, up) => {
                tracing::info!(link = self.core.link_name(id).unwrap_or("?"), up, "link state");
                self.core.set_link_up(id, up);
            }
            Control::Report(reply) => {
                self.fold_overflow();
                let core = &self.core;
                let report = core
                    .link_ids()
                    .filter_map(|id| {
                        let name = core.link_name(id)?.to_string();
                        Some(LinkReport { id, name, counters: core.counters(id)? })
                    })
                    .collect();
                let _ = reply.send(report);
            }
        }
    }

    /// Moves the input-queue overflow counts of the link tasks into the links' counters.
    fn fold_overflow(&mut self) {
        for input in &self.inputs {
            let dropped = input.overflow.swap(0, Ordering::Relaxed);
            if dropped > 0 {
                self.core.count_rx_overflow(input.link, dropped);
            }
        }
    }

    /// One round over the links' input queues, at most [`INPUT_BURST`] chunks from each; stops
    /// early when `stop` says so. Returns whether any input was handled.
    fn input_round(&mut self, stop: &watch::Receiver<bool>) -> bool {
        let count = self.inputs.len();
        let mut worked = false;
        for turn in 0..count {
            let at = (self.next_input + turn) % count;
            for _ in 0..INPUT_BURST {
                let Ok(chunk) = self.inputs[at].rx.try_recv() else { break };
                worked = true;
                self.route_chunk(self.inputs[at].link, &chunk);
                if *stop.borrow() {
                    return true;
                }
            }
        }
        self.next_input = if count == 0 { 0 } else { (self.next_input + 1) % count };
        worked
    }

    /// Routes what the input queues hold now, round robin, until they are empty or `deadline`
    /// passes; whether there was any.
    fn drain_inputs(&mut self, deadline: std::time::Instant) -> bool {
        let mut any = false;
        loop {
            let mut worked = false;
            for at in 0..self.inputs.len() {
                let Ok(chunk) = self.inputs[at].rx.try_recv() else { continue };
                worked = true;
                self.route_chunk(self.inputs[at].link, &chunk);
            }
            any |= worked;
            if !worked || std::time::Instant::now() >= deadline {
                return any;
            }
        }
    }

    /// Routes one chunk of a link's input and delivers what the core decided.
    fn route_chunk(&mut self, link: LinkId, chunk: &Chunk) {
        let now = self.epoch.instant();
        self.core.handle_bytes(now, link, &chunk.data, chunk.end_of_input);
        self.deliver_all();
    }

    /// Runs the core's timers if due; returns when they are next due (tokio time, `None` = never).
    fn timers(&mut self) -> Option<Instant> {
        let now = self.epoch.instant();
        if self.core.poll_timeout().is_some_and(|due| due <= now) {
            self.core.handle_timeout(now);
            self.deliver_all();
        }
        self.core.poll_timeout().and_then(|due| self.epoch.to_tokio(due))
    }

    /// Delivers every decision the core has queued.
    fn deliver_all(&mut self) {
        while let Some(transmit) = self.core.poll_transmit() {
            self.deliver(&transmit);
            self.core.recycle(transmit);
        }
    }

    /// Logs one decided frame and offers it to each destination's queue.
    fn deliver(&mut self, transmit: &Transmit) {
        tracing::trace!(from = %transmit.from, verdict = ?transmit.verdict, to = ?transmit.destinations, "frame");
        if let Some(writer) = self.tlog.as_mut() {
            if let Err(e) = writer.record_now(&transmit.frame) {
                tracing::warn!("tlog write failed, logging stops: {e}");
                self.tlog = None;
            }
        }
        for &id in &transmit.destinations {
            let delivered =
                self.sinks.get(&id).is_some_and(|sink| sink.offer(id, transmit.frame_for(id)));
            if !delivered {
                self.core.tx_failed(id, transmit.frame.len());
            }
        }
    }

    /// Logs every link's counters after `label` and flushes the tlog (a failed flush ends logging).
    fn status(&mut self, label: &str) {
        self.fold_overflow();
        tracing::info!("{label}: {}", self.core.status_line());
        if let Some(tlog) = self.tlog.as_mut() {
            if let Err(e) = tlog.flush() {
                tracing::warn!("tlog flush failed, logging stops: {e}");
                self.tlog = None;
            }
        }
    }
}

/// The router task: control first, then input round robin, a status line now and then; stops as
/// soon as the shutdown flag is raised (or every handle is gone).
async fn run(
    options: ServiceOptions,
    mut control: mpsc::Receiver<Control>,
    mut shutdown: watch::Receiver<bool>,
) {
    let epoch = Epoch::now();
    let start = Instant::now();
    let service = Service {
        core: RouterCore::new(options.routing.clone(), MessageTable::propsonar()),
        sinks: BTreeMap::new(),
        inputs: Vec::new(),
        next_input: 0,
        wake: Arc::new(Notify::new()),
        tlog: options.tlog,
        epoch,
        closed: false,
        handovers: Vec::new(),
    };
    let shared = SharedService(Arc::new(Mutex::new(service)));
    let wake = shared.lock().map(|s| s.wake.clone()).unwrap_or_default();
    let status_period =
        if options.status_interval.is_zero() { NO_STATUS_PERIOD } else { options.status_interval };
    let mut next_status = start.checked_add(status_period).unwrap_or(start + NO_STATUS_PERIOD);
    loop {
        if *shutdown.borrow() {
            break;
        }
        let (core_due, worked) = {
            let Ok(mut service) = shared.lock() else { break };
            while let Ok(command) = control.try_recv() {
                service.control(command, &shared);
            }
            if Instant::now() >= next_status {
                service.status("status");
                next_status = Instant::now().checked_add(status_period).unwrap_or(next_status);
            }
            (service.timers(), service.input_round(&shutdown))
        };
        if worked {
            // Let link tasks run between rounds (they share the runtime's threads).
            tokio::task::yield_now().await;
            continue;
        }
        let wake_at = core_due.map_or(next_status, |due| due.min(next_status));
        tokio::select! {
            biased;
            changed = shutdown.changed() => {
                if changed.is_err() {
                    break;
                }
            }
            command = control.recv() => {
                let Some(command) = command else { break };
                let Ok(mut service) = shared.lock() else { break };
                service.control(command, &shared);
            }
            _ = wake.notified() => {}
            _ = tokio::time::sleep_until(wake_at) => {}
        }
    }
    // What peers handed over before the shutdown is still routed (bounded by FINAL_DRAIN): the
    // input queues, and between rounds what the internal links' tasks still move into them.
    let deadline = std::time::Instant::now() + FINAL_DRAIN;
    let mut quiet_rounds = 0;
    while std::time::Instant::now() < deadline {
        let (worked, waiting) = shared
            .lock()
            .map(|mut s| (s.drain_inputs(deadline), s.handovers_pending()))
            .unwrap_or((false, false));
        quiet_rounds = if worked { 0 } else { quiet_rounds + 1 };
        if quiet_rounds >= 2 && !waiting {
            break;
        }
        if waiting && !worked {
            // A hand-over's task has not run yet: give the other threads time, not just a turn.
            tokio::time::sleep(Duration::from_millis(1)).await;
        } else {
            tokio::task::yield_now().await;
        }
    }
    let stopped = shared.0.lock();
    if let Ok(mut service) = stopped {
        service.status("final status");
        // Links find the router gone: their input queues close, their routing calls fail.
        service.closed = true;
        service.inputs.clear();
        service.sinks.clear();
    }
}
