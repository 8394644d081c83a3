//! Link faults as a wrapper, in the manner of smoltcp's `FaultInjector`: drop windows and a
//! seeded loss probability, on a route of the virtual driver or around any node's traffic.

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;

use super::{Duration, Instant, Node, Sender};

/// SplitMix64's increment and output mixers (Steele, Lea, Flood 2014): a tiny seeded generator,
/// so the router needs no RNG crate for its fault injection.
const SPLITMIX_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;
const SPLITMIX_MIX1: u64 = 0xbf58_476d_1ce4_e5b9;
const SPLITMIX_MIX2: u64 = 0x94d0_49bb_1331_11eb;
/// 2^-53: a uniform `f64` in [0, 1) from the top 53 bits.
const UNIT_F64: f64 = 1.0 / (1u64 << 53) as f64;

/// What traffic to lose: every message in a drop window, and each other one with a probability.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFault {
    /// No message passes in these windows `[start, start + length)`.
    drops: Vec<(Instant, Duration)>,
    loss_probability: f64,
    state: u64,
    /// Messages lost so far.
    pub lost: u64,
}

impl LinkFault {
    /// No faults yet; `seed` drives the random losses.
    pub fn new(seed: u64) -> Self {
        LinkFault { drops: Vec::new(), loss_probability: 0.0, state: seed, lost: 0 }
    }

    /// Loses everything from `start` for `length`.
    pub fn with_drop(mut self, start: Instant, length: Duration) -> Self {
        self.drops.push((start, length));
        self
    }

    /// Loses everything in each window `(start_s, length_s)` (seconds after the epoch, as a
    /// user writes them).
    pub fn with_drops_s(self, windows_s: &[(f64, f64)]) -> Self {
        windows_s.iter().fold(self, |f, &(start_s, length_s)| {
            f.with_drop(
                Instant::from_secs_f64(start_s),
                propsonar_time::duration_from_secs_f64(length_s),
            )
        })
    }

    /// Loses each message outside the windows with `probability` (clamped to 0..=1; NaN is 0).
    pub fn with_loss(mut self, probability: f64) -> Self {
        self.loss_probability =
            if probability.is_nan() { 0.0 } else { probability.clamp(0.0, 1.0) };
        self
    }

    /// True when the link is down at `now` (inside a drop window).
    pub fn is_down(&self, now: Instant) -> bool {
        self.drops.iter().any(|&(start, length)| now >= start && now < start + length)
    }

    /// Decides the fate of one message at `now`: true when it passes.
    pub fn pass(&mut self, now: Instant) -> bool {
        let lost = self.is_down(now)
            || (self.loss_probability > 0.0 && self.unit() < self.loss_probability);
        if lost {
            self.lost += 1;
        }
        !lost
    }

    fn unit(&mut self) -> f64 {
        self.state = self.state.wrapping_add(SPLITMIX_GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(SPLITMIX_MIX1);
        z = (z ^ (z >> 27)).wrapping_mul(SPLITMIX_MIX2);
        z ^= z >> 31;
        (z >> 11) as f64 * UNIT_F64
    }
}

/// A node whose traffic, both ways, goes through a [`LinkFault`]: usable on the virtual driver
/// and on the real-time one alike.
#[derive(Debug)]
pub struct FaultyNode<N> {
    pub inner: N,
    pub fault: LinkFault,
    now: Instant,
}

impl<N: Node> FaultyNode<N> {
    pub fn new(inner: N, fault: LinkFault) -> Self {
        FaultyNode { inner, fault, now: Instant::ZERO }
    }
}

impl<N: Node> Node for FaultyNode<N> {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        self.now = now;
        if self.fault.pass(now) {
            self.inner.handle_message(now, header, message);
        }
    }

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        // transmits are polled right after a handle_*: their time is the last one seen
        loop {
            let out = self.inner.poll_transmit()?;
            if self.fault.pass(self.now) {
                return Some(out);
            }
        }
    }

    fn poll_timeout(&self) -> Option<Instant> {
        self.inner.poll_timeout()
    }

    fn handle_timeout(&mut self, now: Instant) {
        self.now = now;
        self.inner.handle_timeout(now);
    }

    fn done(&self) -> bool {
        self.inner.done()
    }
}
