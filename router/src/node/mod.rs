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

#[cfg(test)]
mod tests;
