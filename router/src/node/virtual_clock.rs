//! The virtual-clock driver: jumps to the earliest `poll_timeout` of its nodes, calls the due
//! ones in order and delivers what they send along its routes through real MAVLink frames.

use super::fault::LinkFault;
use super::{is_due, DriveEnd, Instant, Node, Sender, Wire};
use propsonar_dialect::propsonar::MavMessage;

/// A node's place in the slice handed to [`VirtualDriver::step`].
pub type NodeId = usize;
/// A route's index, in the order routes were connected.
pub type RouteId = usize;

#[derive(Debug)]
struct Route {
    from: NodeId,
    to: NodeId,
    wire: Wire,
    fault: Option<LinkFault>,
}

/// Runs a set of nodes on virtual time. Within one step the nodes are visited in slice order: a
/// due node gets `handle_timeout`, then every node's transmits are delivered at once, so a reply
/// to a message delivered earlier in the step leaves at its sender's next visit.
#[derive(Debug, Default)]
pub struct VirtualDriver {
    now: Instant,
    routes: Vec<Route>,
}

impl VirtualDriver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Messages sent by node `from` reach node `to`.
    pub fn connect(&mut self, from: NodeId, to: NodeId) -> RouteId {
        self.routes.push(Route { from, to, wire: Wire::new(), fault: None });
        self.routes.len() - 1
    }

    /// [`Self::connect`] through a [`LinkFault`].
    pub fn connect_faulty(&mut self, from: NodeId, to: NodeId, fault: LinkFault) -> RouteId {
        self.routes.push(Route { from, to, wire: Wire::new(), fault: Some(fault) });
        self.routes.len() - 1
    }

    /// The time of the last step (the epoch before the first).
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Frames that failed the wire round trip on any route (should be 0).
    pub fn wire_errors(&self) -> u64 {
        self.routes.iter().map(|r| r.wire.errors).sum()
    }

    /// Messages the fault of `route` lost (0 for a route without one or an unknown id).
    pub fn lost(&self, route: RouteId) -> u64 {
        self.routes.get(route).and_then(|r| r.fault.as_ref()).map_or(0, |f| f.lost)
    }

    /// One step: to the earliest timer of `nodes` (never back in time). Returns the step's time,
    /// or `None` when no node has a timer armed.
    pub fn step(&mut self, nodes: &mut [&mut dyn Node]) -> Option<Instant> {
        let next = nodes.iter().filter_map(|n| n.poll_timeout()).min()?;
        self.now = self.now.max(next);
        let now = self.now;
        let mut sent: Vec<(Sender, MavMessage)> = Vec::new();
        for from in 0..nodes.len() {
            if is_due(&*nodes[from], now) {
                nodes[from].handle_timeout(now);
            }
            sent.extend(std::iter::from_fn(|| nodes[from].poll_transmit()));
            for (sender, message) in sent.drain(..) {
                self.deliver(nodes, from, now, sender, &message);
            }
        }
        Some(now)
    }

    fn deliver(
        &mut self,
        nodes: &mut [&mut dyn Node],
        from: NodeId,
        now: Instant,
        sender: Sender,
        message: &MavMessage,
    ) {
        for route in self.routes.iter_mut().filter(|r| r.from == from) {
            if route.fault.as_mut().is_some_and(|f| !f.pass(now)) {
                continue;
            }
            let Some(to) = nodes.get_mut(route.to) else { continue };
            if let Some((header, decoded)) = route.wire.carry(sender, message) {
                to.handle_message(now, &header, &decoded);
            }
        }
    }

    /// Steps until node `watch` is done, `deadline` passes or no timer is armed.
    pub fn run(
        &mut self,
        nodes: &mut [&mut dyn Node],
        watch: NodeId,
        deadline: Instant,
    ) -> DriveEnd {
        loop {
            if nodes.get(watch).is_some_and(|n| n.done()) {
                return DriveEnd::Done;
            }
            match self.step(nodes) {
                None => return DriveEnd::Idle,
                Some(now) if now >= deadline => return DriveEnd::Deadline,
                Some(_) => {}
            }
        }
    }
}
