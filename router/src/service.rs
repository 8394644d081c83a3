//! The tokio side of the router: one task owns the [`RouterCore`], receives bytes from the link
//! tasks, and hands each decided frame to the destination links' queues (never blocking on a slow
//! link: a full queue is a counted drop). Also the in-process [`InternalLink`] for components.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use tokio::time::{Instant, MissedTickBehavior};

use super::{LinkCounters, LinkId, LinkOptions, RouterCore, RouterOptions, Transmit};
use crate::mavframe::MessageTable;
use crate::tlog::TlogWriter;

/// A frame as the router passes it around: the received bytes, shared by all destinations.
pub type RawFrame = Arc<[u8]>;

/// Commands queued towards the router task (bounded: link tasks wait when it is busy).
const COMMAND_QUEUE_LEN: usize = 4096;
/// Frames queued towards one link before further frames for it are dropped.
pub const LINK_QUEUE_LEN: usize = 1024;
/// Frames an internal component may queue towards the router.
const INTERNAL_INPUT_QUEUE_LEN: usize = 256;

/// The router task has stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the router has stopped")]
pub struct RouterClosed;

/// A frame for one of the routing links a link task serves (a UDP server serves one per peer).
#[derive(Debug, Clone)]
pub struct Outbound {
    pub link: LinkId,
    pub frame: RawFrame,
}

/// Where the router puts frames for a link.
#[derive(Debug, Clone)]
pub enum LinkSink {
    /// A task serving several routing links on one queue (UDP server).
    Tagged(mpsc::Sender<Outbound>),
    /// A task serving exactly this link.
    Frames(mpsc::Sender<RawFrame>),
}

impl LinkSink {
    /// Queues without waiting; false if the queue is full or closed.
    fn offer(&self, link: LinkId, frame: &RawFrame) -> bool {
        match self {
            LinkSink::Tagged(tx) => tx.try_send(Outbound { link, frame: frame.clone() }).is_ok(),
            LinkSink::Frames(tx) => tx.try_send(frame.clone()).is_ok(),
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

#[derive(Debug)]
enum Command {
    Attach { options: Box<LinkOptions>, sink: LinkSink, reply: oneshot::Sender<LinkId> },
    Detach(LinkId),
    SetUp(LinkId, bool),
    Bytes { link: LinkId, data: Vec<u8>, end_of_input: bool },
    Report(oneshot::Sender<Vec<LinkReport>>),
    Shutdown(oneshot::Sender<()>),
}

/// A cloneable handle for link tasks and components to talk to the router task.
#[derive(Debug, Clone)]
pub struct RouterHandle {
    tx: mpsc::Sender<Command>,
}

impl RouterHandle {
    /// Adds a routing link whose frames go to `sink`.
    pub async fn attach(
        &self,
        options: LinkOptions,
        sink: LinkSink,
    ) -> Result<LinkId, RouterClosed> {
        let (reply, id) = oneshot::channel();
        self.send(Command::Attach { options: Box::new(options), sink, reply }).await?;
        id.await.map_err(|_| RouterClosed)
    }

    /// Removes a routing link (a UDP peer gone quiet, a TCP client gone).
    pub async fn detach(&self, link: LinkId) {
        // If the router is gone there is nothing left to detach from.
        let _ = self.send(Command::Detach(link)).await;
    }

    /// Marks a link up or down (serial port unplugged, TCP connection lost).
    pub async fn set_up(&self, link: LinkId, up: bool) {
        let _ = self.send(Command::SetUp(link, up)).await;
    }

    /// Bytes received on `link`; `end_of_input` for a whole datagram (UDP) or frame (internal).
    pub async fn bytes(
        &self,
        link: LinkId,
        data: Vec<u8>,
        end_of_input: bool,
    ) -> Result<(), RouterClosed> {
        self.send(Command::Bytes { link, data, end_of_input }).await
    }

    /// Every link's counters.
    pub async fn counters(&self) -> Result<Vec<LinkReport>, RouterClosed> {
        let (reply, report) = oneshot::channel();
        self.send(Command::Report(reply)).await?;
        report.await.map_err(|_| RouterClosed)
    }

    /// Attaches an in-process component (controller, SITL piece, heartbeat) as a local link.
    pub async fn add_internal_link(&self, name: &str) -> Result<InternalLink, RouterClosed> {
        let (out_tx, out_rx) = mpsc::channel(LINK_QUEUE_LEN);
        let options = LinkOptions { name: name.to_string(), local: true, ..LinkOptions::default() };
        let id = self.attach(options, LinkSink::Frames(out_tx)).await?;
        let (in_tx, mut in_rx) = mpsc::channel::<Vec<u8>>(INTERNAL_INPUT_QUEUE_LEN);
        let handle = self.clone();
        tokio::spawn(async move {
            while let Some(frame) = in_rx.recv().await {
                if handle.bytes(id, frame, true).await.is_err() {
                    return;
                }
            }
            handle.detach(id).await;
        });
        Ok(InternalLink { id, tx: in_tx, rx: out_rx })
    }

    async fn send(&self, command: Command) -> Result<(), RouterClosed> {
        self.tx.send(command).await.map_err(|_| RouterClosed)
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
    task: JoinHandle<()>,
}

impl Router {
    /// Starts the router task on the current tokio runtime.
    pub fn spawn(options: ServiceOptions) -> Router {
        let (tx, rx) = mpsc::channel(COMMAND_QUEUE_LEN);
        let task = tokio::spawn(run(options, rx));
        Router { handle: RouterHandle { tx }, task }
    }

    pub fn handle(&self) -> RouterHandle {
        self.handle.clone()
    }

    /// See [`RouterHandle::add_internal_link`].
    pub async fn add_internal_link(&self, name: &str) -> Result<InternalLink, RouterClosed> {
        self.handle.add_internal_link(name).await
    }

    /// Logs the final status line, flushes the tlog and stops the router task; link tasks end
    /// when they next talk to it.
    pub async fn shutdown(self) {
        let (reply, done) = oneshot::channel();
        if self.handle.send(Command::Shutdown(reply)).await.is_ok() {
            let _ = done.await;
        }
        let _ = self.task.await;
    }
}

/// The router task: commands in, frames out, a status line now and then.
async fn run(mut options: ServiceOptions, mut commands: mpsc::Receiver<Command>) {
    let mut core = RouterCore::new(options.routing.clone(), MessageTable::propsonar());
    let mut sinks: std::collections::HashMap<LinkId, LinkSink> = std::collections::HashMap::new();
    let start = Instant::now();
    let status_period = if options.status_interval.is_zero() {
        Duration::from_secs(u64::from(u32::MAX))
    } else {
        options.status_interval
    };
    let mut status = tokio::time::interval_at(start + status_period, status_period);
    status.set_missed_tick_behavior(MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            command = commands.recv() => {
                let Some(command) = command else { break };
                match command {
                    Command::Attach { options: link_options, sink, reply } => {
                        let name = link_options.name.clone();
                        let id = core.add_link(*link_options);
                        sinks.insert(id, sink);
                        tracing::info!(link = %name, id = %id, "link attached");
                        let _ = reply.send(id);
                    }
                    Command::Detach(id) => {
                        tracing::info!(link = core.link_name(id).unwrap_or("?"), id = %id, "link detached");
                        core.remove_link(id);
                        sinks.remove(&id);
                    }
                    Command::SetUp(id, up) => {
                        tracing::info!(link = core.link_name(id).unwrap_or("?"), up, "link state");
                        core.set_link_up(id, up);
                    }
                    Command::Bytes { link, data, end_of_input } => {
                        core.handle_bytes(start.elapsed(), link, &data, end_of_input);
                        while let Some(transmit) = core.poll_transmit() {
                            deliver(&mut core, &sinks, &mut options.tlog, transmit);
                        }
                    }
                    Command::Report(reply) => {
                        let report = core
                            .link_ids()
                            .filter_map(|id| {
                                let name = core.link_name(id)?.to_string();
                                Some(LinkReport { id, name, counters: core.counters(id)? })
                            })
                            .collect();
                        let _ = reply.send(report);
                    }
                    Command::Shutdown(reply) => {
                        tracing::info!("final status: {}", core.status_line());
                        if let Some(tlog) = options.tlog.as_mut() {
                            if let Err(e) = tlog.flush() {
                                tracing::warn!("tlog flush failed: {e}");
                            }
                        }
                        let _ = reply.send(());
                        return;
                    }
                }
            }
            _ = status.tick() => {
                tracing::info!("status: {}", core.status_line());
                if let Some(tlog) = options.tlog.as_mut() {
                    if let Err(e) = tlog.flush() {
                        tracing::warn!("tlog flush failed, logging stops: {e}");
                        options.tlog = None;
                    }
                }
            }
        }
    }
    if let Some(tlog) = options.tlog.as_mut() {
        let _ = tlog.flush();
    }
}

/// Logs one decided frame and offers it to each destination's queue.
fn deliver(
    core: &mut RouterCore,
    sinks: &std::collections::HashMap<LinkId, LinkSink>,
    tlog: &mut Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
    transmit: Transmit,
) {
    tracing::trace!(from = %transmit.from, verdict = ?transmit.verdict, to = ?transmit.destinations, "frame");
    if let Some(writer) = tlog.as_mut() {
        if let Err(e) = writer.record_now(&transmit.frame) {
            tracing::warn!("tlog write failed, logging stops: {e}");
            *tlog = None;
        }
    }
    for &id in &transmit.destinations {
        let delivered = sinks.get(&id).is_some_and(|sink| sink.offer(id, transmit.frame_for(id)));
        if !delivered {
            core.tx_failed(id, transmit.frame.len());
        }
    }
}
