//! A UDP link's receive thread (Linux, where the router has its UDP thread): it blocks in
//! `recvmmsg` itself, so a wake-up is one system call for the datagrams and none for readiness.
//! Routed on the way (under the service's lock, as on the UDP thread) and sent from the
//! destination's socket at once, a forwarded frame costs a receive and a send: mavlink-router's
//! epoll loop pays an `epoll_wait` beside them for every wake-up.
//!
//! The receive times out every [`RECEIVE_TIMEOUT`] so that the thread looks at the time (peer
//! expiry). When its link's task ends (the router stops or its runtime goes) the task's
//! [`StopReceiving`] is dropped: it shuts the socket's receive side, which wakes the blocked
//! receive at once, and waits for the thread to end, so that the socket is closed (its port free
//! again) when the router's shutdown returns.

use std::io;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::time::Instant;

/// The time now, read from the system clock: a receive thread is never on a runtime, let alone
/// a paused one, so tokio's `Instant::now` (which looks for a paused clock in a thread-local
/// first, where tests enable that) would only add a lookup per receive.
fn now() -> Instant {
    Instant::from_std(std::time::Instant::now())
}

use super::batch::DatagramBatch;
use super::DatagramSocket;

/// Longest a receive waits before the thread looks at the time and whether to stop.
pub const RECEIVE_TIMEOUT: Duration = Duration::from_millis(200);
/// Consecutive failed receives (not timeouts) after which the thread pauses for
/// [`RECEIVE_TIMEOUT`] instead of retrying at once (a socket in a persistent error state must not
/// spin a core).
const ERRORS_BEFORE_PAUSE: u32 = 100;

/// What a receive thread does with what it receives.
pub trait Receive: Send + 'static {
    /// The datagrams of one receive, all received by `now`.
    fn datagrams(&mut self, batch: &DatagramBatch, now: Instant) -> ControlFlow<()>;
    /// After every receive and every timeout.
    fn tick(&mut self, now: Instant) -> ControlFlow<()>;
}

/// Longest [`StopReceiving`]'s drop waits for the thread (it is left to end on its own after).
const STOP_PATIENCE: Duration = Duration::from_secs(1);

/// Dropped, ends the receive thread and waits for it (at most [`STOP_PATIENCE`]).
#[derive(Debug)]
pub struct StopReceiving {
    stop: Arc<AtomicBool>,
    socket: Arc<DatagramSocket>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for StopReceiving {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Wakes a receive blocked on the socket (Linux does so even for an unconnected UDP
        // socket, while reporting ENOTCONN); the socket still sends.
        let _ = nix::sys::socket::shutdown(
            std::os::fd::AsRawFd::as_raw_fd(self.socket.socket()),
            nix::sys::socket::Shutdown::Read,
        );
        let Some(thread) = self.thread.take() else { return };
        let waited = std::time::Instant::now();
        while !thread.is_finished() {
            if waited.elapsed() > STOP_PATIENCE {
                tracing::warn!("a udp receive thread did not end within {STOP_PATIENCE:?}");
                return;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        let _ = thread.join();
    }
}

/// Starts the thread receiving from `socket` (made with [`DatagramSocket::blocking`]).
pub fn spawn(
    link: String,
    socket: Arc<DatagramSocket>,
    mut receive: impl Receive,
) -> io::Result<StopReceiving> {
    let stop = Arc::new(AtomicBool::new(false));
    let stopping = stop.clone();
    let name = crate::datagram_thread::THREAD_NAME.to_string();
    let receiving = socket.clone();
    let thread = std::thread::Builder::new().name(name).spawn(move || {
        let socket = receiving;
        let mut batch = DatagramBatch::new();
        let mut errors = 0u32;
        let mut size = BatchSize::default();
        while !stopping.load(Ordering::Relaxed) {
            let flow = match batch.recv_waiting(socket.socket(), size.at_most()) {
                Ok(count) => {
                    errors = 0;
                    let now = now();
                    size.received(count, now);
                    receive.datagrams(&batch, now)
                }
                Err(e) if is_timeout(&e) => ControlFlow::Continue(()),
                Err(e) => {
                    // ICMP errors from earlier sends (a refused send while nobody listened yet)
                    // surface here: logged, not fatal.
                    tracing::debug!(link = %link, "udp receive error: {e}");
                    errors += 1;
                    if errors >= ERRORS_BEFORE_PAUSE {
                        tracing::warn!(link = %link, "udp receive keeps failing ({e}): pausing");
                        std::thread::sleep(RECEIVE_TIMEOUT);
                        errors = 0;
                    }
                    ControlFlow::Continue(())
                }
            };
            if flow.is_break() || receive.tick(now()).is_break() {
                break;
            }
        }
    })?;
    Ok(StopReceiving { stop, socket, thread: Some(thread) })
}

/// How many datagrams to take per receive: one while they come one at a time (a receive of
/// several looks for a second datagram each time, for nothing), a whole batch once they come
/// faster than one per [`QUICK_SUCCESSION`] or several at once.
#[derive(Debug, Default)]
struct BatchSize {
    single: bool,
    /// Receives in a row that took one datagram.
    ones: u32,
    last: Option<Instant>,
}

/// Receives returning closer together than this mean datagrams are queueing.
const QUICK_SUCCESSION: Duration = Duration::from_micros(50);
/// Receives of one datagram in a row before taking one at a time.
const ONES_BEFORE_SINGLE: u32 = 8;

impl BatchSize {
    fn at_most(&self) -> usize {
        if self.single {
            1
        } else {
            super::batch::BATCH
        }
    }

    fn received(&mut self, count: usize, now: Instant) {
        let quick =
            self.last.is_some_and(|last| now.saturating_duration_since(last) < QUICK_SUCCESSION);
        self.last = Some(now);
        if count > 1 || quick {
            self.single = false;
            self.ones = 0;
        } else {
            self.ones = self.ones.saturating_add(1);
            self.single = self.ones >= ONES_BEFORE_SINGLE;
        }
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::batch::BATCH;

    #[test]
    fn datagrams_one_at_a_time_are_taken_singly_and_a_queue_brings_the_batch_back() {
        let mut size = BatchSize::default();
        let mut now = Instant::now();
        let spaced = Duration::from_millis(1);
        assert_eq!(size.at_most(), BATCH, "a whole batch to begin with");
        for i in 1..=ONES_BEFORE_SINGLE {
            now += spaced;
            size.received(1, now);
            let expected = if i < ONES_BEFORE_SINGLE { BATCH } else { 1 };
            assert_eq!(size.at_most(), expected, "after {i} single receives 1 ms apart");
        }
        // One datagram, but right after the one before: they queue.
        now += QUICK_SUCCESSION / 2;
        size.received(1, now);
        assert_eq!(size.at_most(), BATCH);
        // Spaced again: single after as many in a row as before, never sooner.
        for _ in 1..ONES_BEFORE_SINGLE {
            now += spaced;
            size.received(1, now);
            assert_eq!(size.at_most(), BATCH);
        }
        now += spaced;
        size.received(1, now);
        assert_eq!(size.at_most(), 1);
        // Several at once (a batch mode receive) bring the batch back as well.
        now += spaced;
        size.received(3, now);
        assert_eq!(size.at_most(), BATCH);
    }
}
