//! Sans-IO MAVLink nodes (a companion core, a mock autopilot, a simulated sensor) and the one
//! driver that runs any set of them, on a virtual clock ([`VirtualDriver`]) or in real time over
//! the router's internal link ([`drive`], `tokio` feature); faults wrap a node or a link ([`fault`]).

pub mod fault;
#[cfg(feature = "tokio")]
mod real_time;
mod virtual_clock;
mod wire;

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;
pub use propsonar_time::{Duration, Instant};

#[cfg(feature = "tokio")]
pub use real_time::drive;
pub use virtual_clock::{NodeId, RouteId, VirtualDriver};
pub use wire::Wire;

/// Who sends a message: (system id, component id).
pub type Sender = (u8, u8);

/// A sans-IO node in the quinn-proto manner: messages and timeouts in, messages out, and when it
/// next wants to be called. It never reads a clock; `now` is the driver's.
pub trait Node {
    /// A message routed to us (decoded from a real MAVLink frame).
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage);
    /// Next message to send, with its sender.
    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)>;
    /// When [`Node::handle_timeout`] is next due (`None`: no timer armed).
    fn poll_timeout(&self) -> Option<Instant>;
    /// Called at or after [`Node::poll_timeout`].
    fn handle_timeout(&mut self, now: Instant);
    /// True when the node has nothing more to do.
    fn done(&self) -> bool {
        false
    }
}

/// True when `node`'s timer is due at `now`.
pub fn is_due(node: &dyn Node, now: Instant) -> bool {
    node.poll_timeout().is_some_and(|t| t <= now)
}

/// Why driving stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveEnd {
    /// The node said it is done.
    Done,
    /// The deadline passed.
    Deadline,
    /// The router went away.
    RouterClosed,
    /// Ctrl-C.
    Interrupted,
    /// No node has a timer armed and nothing is in flight (virtual clock only).
    Idle,
}

/// A periodic timer: due at `next`, then every `period` after (skipping ahead, not catching up,
/// when called late by more than a period). The building block of the nodes' `poll_timeout`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Periodic {
    next: Instant,
    period: Duration,
}

impl Periodic {
    /// First due at `first`.
    pub fn new(first: Instant, period: Duration) -> Self {
        Periodic { next: first, period }
    }

    /// When it is next due.
    pub fn next(&self) -> Instant {
        self.next
    }

    /// Moves the next due time (e.g. a first tick later than the epoch).
    pub fn set_next(&mut self, next: Instant) {
        self.next = next;
    }

    /// True (and re-armed) when due at `now`.
    pub fn fire(&mut self, now: Instant) -> bool {
        if now < self.next {
            return false;
        }
        self.next += self.period;
        if self.next <= now {
            // far behind (a stalled process): skip ahead instead of firing in a burst
            self.next = now + self.period;
        }
        true
    }
}

/// A FIFO of messages waiting for `poll_transmit`.
#[derive(Debug, Default)]
pub struct Outbox {
    queue: std::collections::VecDeque<(Sender, MavMessage)>,
}

impl Outbox {
    pub fn push(&mut self, sender: Sender, message: MavMessage) {
        self.queue.push_back((sender, message));
    }

    pub fn pop(&mut self) -> Option<(Sender, MavMessage)> {
        self.queue.pop_front()
    }

    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

/// What a node does on each period of its one [`Periodic`] timer; [`PeriodicNode`] turns it into a
/// [`Node`] (the timer, the outbox and the three `Node` methods around them are the same for all).
pub trait OnPeriod {
    /// A message routed to the node (ignored by default).
    fn handle_message(&mut self, _now: Instant, _header: &MavHeader, _message: &MavMessage) {}
    /// The timer fired at `now`: queue what to send.
    fn on_period(&mut self, now: Instant, outbox: &mut Outbox);
}

/// An [`OnPeriod`] behaviour with its timer and outbox: a [`Node`]. Derefs to the behaviour, so
/// its state stays readable (and writable) through the node.
#[derive(Debug)]
pub struct PeriodicNode<T> {
    inner: T,
    timer: Periodic,
    outbox: Outbox,
}

impl<T> PeriodicNode<T> {
    /// `inner`, called on every period of `timer`.
    pub fn new(inner: T, timer: Periodic) -> Self {
        PeriodicNode { inner, timer, outbox: Outbox::default() }
    }

    /// The behaviour, unwrapped.
    pub fn into_inner(self) -> T {
        self.inner
    }
}

impl<T> std::ops::Deref for PeriodicNode<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.inner
    }
}

impl<T> std::ops::DerefMut for PeriodicNode<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.inner
    }
}

impl<T: OnPeriod> Node for PeriodicNode<T> {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        self.inner.handle_message(now, header, message);
    }
    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        self.outbox.pop()
    }
    fn poll_timeout(&self) -> Option<Instant> {
        Some(self.timer.next())
    }
    fn handle_timeout(&mut self, now: Instant) {
        if self.timer.fire(now) {
            self.inner.on_period(now, &mut self.outbox);
        }
    }
}

#[cfg(test)]
mod tests;
