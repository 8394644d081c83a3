//! The sans-IO routing core: links, the table of where each (sysid, compid) was heard, and the
//! decision for every frame. Fed with time and bytes; never touches a socket or a clock.
//!
//! Rules (mavlink.io routing guide, mavlink-router): learn the source of every checked frame on the
//! link it came in on; a frame never goes back out of that link, nor to a link where its source was
//! heard; targeted frames go only where the target was heard (target_component 0 = any component;
//! an exact target heard on several links goes to the one heard most recently, so the target never
//! gets it twice); unknown targets are dropped; everything else is broadcast.

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::time::Duration;

use super::counters::LinkCounters;
use super::dedup::Dedup;
use super::filter::Filter;
use crate::mavframe::{Frame, FrameError, FrameSplitter, MessageTable, SplitterStats};

/// A link of the router (a serial port, a UDP peer, a TCP client, an in-process component).
/// Ids are never reused while the router lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub u32);

impl std::fmt::Display for LinkId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// How a link takes part in routing.
#[derive(Debug, Clone, Default)]
pub struct LinkOptions {
    /// Shown in logs and the status line.
    pub name: String,
    /// An in-process component of this companion (heartbeat, controller). A frame from a local
    /// component's (sysid, compid) that comes back in on an outside link is a loop and is dropped.
    pub local: bool,
    /// What the router accepts from this link.
    pub filter_in: Filter,
    /// What the router sends to this link.
    pub filter_out: Filter,
}

/// Router-wide options.
#[derive(Debug, Clone)]
pub struct RouterOptions {
    /// Drop frames whose exact bytes were routed less than this long ago; zero = off.
    pub dedup_window: Duration,
    /// Forward frames with message ids outside the dialect (unchecked, broadcast). mavlink-router
    /// does: they may be messages only the ground station and the flight stack know.
    pub forward_unknown: bool,
}

impl Default for RouterOptions {
    fn default() -> Self {
        RouterOptions { dedup_window: Duration::ZERO, forward_unknown: true }
    }
}

/// What the router did with one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Sent to the destinations listed (possibly none: a broadcast with nobody else to hear it).
    Forwarded,
    /// Targeted at a system/component not heard on any other link.
    NoRoute,
    /// Rejected by the input filter of the link it came from.
    Filtered,
    /// Same bytes already routed within the dedup window.
    Duplicate,
    /// A local component's frame coming back in from outside.
    Loop,
    /// Unknown message id and `forward_unknown` is off.
    Unknown,
    /// Not a valid frame (only from [`RouterCore::handle_frame`]; the splitter skips such bytes).
    Invalid(FrameError),
}

/// The decision for one frame handed in whole.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decision {
    pub verdict: Verdict,
    pub destinations: Vec<LinkId>,
}

/// A frame that arrived, with the decision: what the I/O side must send where.
#[derive(Debug, Clone)]
pub struct Transmit {
    /// The received bytes, unchanged.
    pub frame: Arc<[u8]>,
    pub from: LinkId,
    pub verdict: Verdict,
    pub destinations: Vec<LinkId>,
}

#[derive(Debug)]
struct LinkState {
    options: LinkOptions,
    counters: LinkCounters,
    splitter: FrameSplitter,
    /// Splitter counters already folded into `counters`.
    splitter_seen: SplitterStats,
    up: bool,
}

/// The routing table and the decision logic.
#[derive(Debug)]
pub struct RouterCore {
    options: RouterOptions,
    table: &'static MessageTable,
    links: BTreeMap<LinkId, LinkState>,
    /// (sysid, compid) -> links it was heard on, with the time it was last heard there.
    routes: BTreeMap<(u8, u8), Vec<(LinkId, Duration)>>,
    dedup: Dedup,
    next_id: u32,
    transmits: VecDeque<Transmit>,
}

impl RouterCore {
    pub fn new(options: RouterOptions, table: &'static MessageTable) -> Self {
        RouterCore {
            dedup: Dedup::new(options.dedup_window),
            options,
            table,
            links: BTreeMap::new(),
            routes: BTreeMap::new(),
            next_id: 0,
            transmits: VecDeque::new(),
        }
    }

    /// Adds a link (up from the start) and returns its id.
    pub fn add_link(&mut self, options: LinkOptions) -> LinkId {
        let id = LinkId(self.next_id);
        self.next_id += 1;
        let state = LinkState {
            options,
            counters: LinkCounters::default(),
            splitter: FrameSplitter::new(),
            splitter_seen: SplitterStats::default(),
            up: true,
        };
        self.links.insert(id, state);
        id
    }

    /// Removes a link and everything learned on it.
    pub fn remove_link(&mut self, id: LinkId) {
        self.links.remove(&id);
        self.routes.retain(|_, heard| {
            heard.retain(|&(link, _)| link != id);
            !heard.is_empty()
        });
    }

    /// Marks a link up or down (a serial port unplugged, a TCP client reconnecting). Frames for a
    /// down link count as its tx drops; what was learned on it stays. Going down drops the partial
    /// frame it was receiving.
    pub fn set_link_up(&mut self, id: LinkId, up: bool) {
        if let Some(link) = self.links.get_mut(&id) {
            if link.up && !up {
                link.splitter.clear();
            }
            link.up = up;
        }
    }

    pub fn link_name(&self, id: LinkId) -> Option<&str> {
        self.links.get(&id).map(|l| l.options.name.as_str())
    }

    /// Work the link's scanner has done (bytes inspected plus bytes checksummed): linear in the
    /// bytes received whatever they are (tests and benches check it).
    pub fn scan_steps(&self, id: LinkId) -> Option<u64> {
        self.links.get(&id).map(|l| l.splitter.scanner_steps())
    }

    pub fn counters(&self, id: LinkId) -> Option<LinkCounters> {
        self.links.get(&id).map(|l| l.counters)
    }

    pub fn link_ids(&self) -> impl Iterator<Item = LinkId> + '_ {
        self.links.keys().copied()
    }

    /// Links on which (sysid, compid) has been heard.
    pub fn links_of(&self, sysid: u8, compid: u8) -> Vec<LinkId> {
        self.routes
            .get(&(sysid, compid))
            .map_or_else(Vec::new, |heard| heard.iter().map(|&(link, _)| link).collect())
    }

    /// The I/O side could not deliver a frame the core sent to `id` (queue full, write failed).
    pub fn tx_failed(&mut self, id: LinkId, len: usize) {
        if let Some(link) = self.links.get_mut(&id) {
            link.counters.tx_frames = link.counters.tx_frames.saturating_sub(1);
            link.counters.tx_bytes = link.counters.tx_bytes.saturating_sub(len as u64);
            link.counters.tx_dropped += 1;
        }
    }

    /// `chunks` of bytes received on `id` were dropped before reaching the core (its own input
    /// queue was full: the link floods faster than the router reads it).
    pub fn count_rx_overflow(&mut self, id: LinkId, chunks: u64) {
        if let Some(link) = self.links.get_mut(&id) {
            link.counters.rx_overflow += chunks;
        }
    }

    /// One line with every link's counters, for the periodic status log.
    pub fn status_line(&self) -> String {
        let parts: Vec<String> = self
            .links
            .values()
            .map(|l| {
                let state = if l.up { "" } else { " (down)" };
                format!("{}{}: {}", l.options.name, state, l.counters)
            })
            .collect();
        parts.join(" | ")
    }

    /// Routes one whole frame (an in-process component's, or a test's) and returns the decision.
    pub fn handle_frame(&mut self, now: Duration, from: LinkId, bytes: &[u8]) -> Decision {
        let frame = match Frame::parse(bytes, self.table) {
            Ok(frame) => frame,
            Err(e) => {
                if let Some(link) = self.links.get_mut(&from) {
                    link.counters.bad_crc += u64::from(matches!(e, FrameError::BadCrc { .. }));
                    link.counters.garbage_bytes += bytes.len() as u64;
                }
                return Decision { verdict: Verdict::Invalid(e), destinations: Vec::new() };
            }
        };
        let (verdict, destinations) = self.route(now, from, &frame);
        Decision { verdict, destinations }
    }

    /// Feeds received bytes of link `from`: frames are reassembled across calls (streams) and each
    /// decision is queued for [`RouterCore::poll_transmit`]. `end_of_input` marks the end of a
    /// datagram: a frame never spans datagrams, so an incomplete tail is discarded.
    pub fn handle_bytes(&mut self, now: Duration, from: LinkId, bytes: &[u8], end_of_input: bool) {
        let Some(link) = self.links.get_mut(&from) else {
            return;
        };
        let mut splitter = std::mem::take(&mut link.splitter);
        splitter.push(bytes);
        while let Some(frame) = splitter.next_frame(self.table, end_of_input) {
            let (verdict, destinations) = self.route(now, from, &frame);
            self.transmits.push_back(Transmit {
                frame: Arc::from(frame.bytes()),
                from,
                verdict,
                destinations,
            });
        }
        if let Some(link) = self.links.get_mut(&from) {
            let stats = splitter.stats();
            let seen = link.splitter_seen;
            link.counters.bad_crc += stats.bad_crc - seen.bad_crc;
            link.counters.garbage_bytes += stats.garbage_bytes - seen.garbage_bytes;
            link.splitter_seen = stats;
            link.splitter = splitter;
        }
    }

    /// The next decision queued by [`RouterCore::handle_bytes`], oldest first.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transmits.pop_front()
    }

    /// The decision for one valid frame; updates the table and the counters.
    fn route(&mut self, now: Duration, from: LinkId, frame: &Frame<'_>) -> (Verdict, Vec<LinkId>) {
        let header = *frame.header();
        let source = (header.sysid, header.compid);
        let Some(link) = self.links.get_mut(&from) else {
            return (Verdict::NoRoute, Vec::new());
        };
        link.counters.rx_frames += 1;
        link.counters.rx_bytes += frame.bytes().len() as u64;
        link.counters.unchecked += u64::from(!frame.is_checked());
        let from_local = link.options.local;
        let verdict = if !link.options.filter_in.accepts(&header) {
            Some(Verdict::Filtered)
        } else if !frame.is_checked() && !self.options.forward_unknown {
            Some(Verdict::Unknown)
        } else if !from_local && self.heard_on_local_link(source) {
            Some(Verdict::Loop)
        } else if self.dedup.is_duplicate(now, frame.bytes()) {
            Some(Verdict::Duplicate)
        } else {
            None
        };
        if let Some(verdict) = verdict {
            self.count_rx_drop(from);
            return (verdict, Vec::new());
        }
        // Only checksum-verified frames teach the table (an unchecked header may be noise).
        if frame.is_checked() {
            self.learn(now, from, source);
        }
        let candidates = match frame.target() {
            Some(target) if target.system != 0 => {
                let links = self.links_for_target(target.system, target.component);
                if links.is_empty() {
                    self.count_rx_drop(from);
                    return (Verdict::NoRoute, Vec::new());
                }
                // A target heard only on the incoming link already had the frame: nothing to do.
                links
            }
            _ => self.links.keys().copied().collect(),
        };
        let source_links = self.links_of(source.0, source.1);
        let mut destinations = Vec::with_capacity(candidates.len());
        for id in candidates {
            if id == from || source_links.contains(&id) {
                continue;
            }
            let Some(link) = self.links.get_mut(&id) else { continue };
            if !link.up || !link.options.filter_out.accepts(&header) {
                link.counters.tx_dropped += u64::from(!link.up);
                continue;
            }
            link.counters.tx_frames += 1;
            link.counters.tx_bytes += frame.bytes().len() as u64;
            destinations.push(id);
        }
        (Verdict::Forwarded, destinations)
    }

    fn count_rx_drop(&mut self, from: LinkId) {
        if let Some(link) = self.links.get_mut(&from) {
            link.counters.rx_dropped += 1;
        }
    }

    fn learn(&mut self, now: Duration, from: LinkId, source: (u8, u8)) {
        let heard = self.routes.entry(source).or_default();
        match heard.iter_mut().find(|(link, _)| *link == from) {
            Some(entry) => entry.1 = now,
            None => heard.push((from, now)),
        }
    }

    fn heard_on_local_link(&self, source: (u8, u8)) -> bool {
        self.routes.get(&source).is_some_and(|heard| {
            heard.iter().any(|(id, _)| self.links.get(id).is_some_and(|l| l.options.local))
        })
    }

    /// Links that lead to the target: for each matching (sysid, compid), the link it was heard on
    /// most recently. Component 0 matches every component of the system.
    fn links_for_target(&self, system: u8, component: u8) -> Vec<LinkId> {
        let range = if component == 0 {
            (system, 0)..=(system, u8::MAX)
        } else {
            (system, component)..=(system, component)
        };
        let mut links: Vec<LinkId> = self
            .routes
            .range(range)
            .filter_map(|(_, heard)| heard.iter().max_by_key(|(_, at)| *at).map(|&(l, _)| l))
            .collect();
        links.sort_unstable();
        links.dedup();
        links
    }
}
