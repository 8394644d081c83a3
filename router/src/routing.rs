//! The sans-IO routing core: links, the table of where each (sysid, compid) was heard, and the
//! decision for every frame. Fed with time and bytes; never touches a socket or a clock.
//!
//! Rules (mavlink.io routing guide, mavlink-router): learn the source of every checked frame on the
//! link it came in on; a frame never goes back out of that link, nor to a link where its source was
//! heard; targeted frames go only where the target was heard (target_component 0 = any component;
//! an exact target heard on several links goes to the one heard most recently, so the target never
//! gets it twice); unknown targets are dropped; everything else is broadcast.
//! Signing and trust rules (see `signing` and `trust`) run before a frame may teach the table.
//! Timers: [`RouterCore::poll_timeout`] says when [`RouterCore::handle_timeout`] is next due (the
//! dedup window forgetting frames); everything else is decided when a frame arrives.

use propsonar_time::{Duration, Instant};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use super::counters::LinkCounters;
use super::dedup::Dedup;
use super::filter::Filter;
use crate::mavframe::{Frame, FrameError, FrameHeader, FrameSplitter, MessageTable, SplitterStats};
use crate::signing::{LinkSigning, SignatureDrop, SigningState};
use crate::trust::{Alert, LinkTrust, Refusal, Trust, TrustOptions};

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
    /// MAVLink 2 signing on this link (`None` = off).
    pub signing: Option<LinkSigning>,
    /// Ground-station command rules of this link.
    pub trust: LinkTrust,
}

/// Router-wide options.
#[derive(Debug, Clone)]
pub struct RouterOptions {
    /// Drop frames whose exact bytes were routed less than this long ago; zero = off.
    pub dedup_window: Duration,
    /// Forward frames with message ids outside the dialect (unchecked, broadcast). mavlink-router
    /// does: they may be messages only the ground station and the flight stack know.
    pub forward_unknown: bool,
    /// Route pinning and who may command or report distances; off by default.
    pub trust: TrustOptions,
    /// The signing clock (10 us units since 2015-01-01 UTC) at core time zero (the driver's
    /// epoch): the I/O side reads the wall clock once at start, the core adds its own `now`.
    pub signing_clock_at_start: u64,
}

impl Default for RouterOptions {
    fn default() -> Self {
        RouterOptions {
            dedup_window: Duration::ZERO,
            forward_unknown: true,
            trust: TrustOptions::default(),
            signing_clock_at_start: 0,
        }
    }
}

/// The sender of frames the router makes itself (its STATUSTEXT warnings) in a [`Transmit`].
pub const ROUTER_ITSELF: LinkId = LinkId(u32::MAX);
/// Signing clock units (10 us) per microsecond of core time: one every ten.
const MICROS_PER_SIGNING_UNIT: u128 = 10;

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
    /// Refused by the link's signing rules.
    Signature(SignatureDrop),
    /// Refused by the trust rules (an impostor, a command or sensor report not allowed).
    Untrusted(Refusal),
}

/// The decision for one frame handed in whole.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decision {
    pub verdict: Verdict,
    pub destinations: Vec<LinkId>,
}

/// A frame that arrived, with the decision: what the I/O side must send where. Hand it back
/// with [`RouterCore::recycle`] once sent: its buffers are reused for a later frame, so routing
/// allocates nothing per frame in steady state.
#[derive(Debug, Clone)]
pub struct Transmit {
    /// The received bytes, unchanged.
    pub frame: Vec<u8>,
    pub from: LinkId,
    pub verdict: Verdict,
    pub destinations: Vec<LinkId>,
    /// Destinations that get their own signed copy instead of `frame`: the companion's own frames
    /// on links that sign (see [`Transmit::frame_for`]).
    pub signed: Vec<(LinkId, Arc<[u8]>)>,
}

impl Transmit {
    /// The bytes to send to destination `link`: its signed copy, else the frame as received.
    pub fn frame_for(&self, link: LinkId) -> &[u8] {
        self.signed.iter().find(|(id, _)| *id == link).map_or(&self.frame, |(_, frame)| frame)
    }
}

/// One link's state. `repr(C)` keeps what every frame touches (the flags, the splitter, the
/// counters) together at the start, in as few cache lines as possible: at 1k frames/s every
/// line is a miss (router/benches/router_core.rs); the options behind them are read only where
/// the flags say they matter.
#[derive(Debug)]
#[repr(C)]
struct LinkState {
    up: bool,
    /// `options.local`.
    local: bool,
    /// `options.filter_in.is_open()`, `options.filter_out.is_open()`: no filter to check.
    filter_in_open: bool,
    filter_out_open: bool,
    /// `None` only while [`RouterCore::handle_bytes`] works with it.
    splitter: Option<FrameSplitter>,
    counters: LinkCounters,
    /// Splitter counters already folded into `counters`.
    splitter_seen: SplitterStats,
    signing: Option<SigningState>,
    options: LinkOptions,
}

impl LinkState {
    fn new(options: LinkOptions) -> Self {
        LinkState {
            up: true,
            local: options.local,
            filter_in_open: options.filter_in.is_open(),
            filter_out_open: options.filter_out.is_open(),
            splitter: Some(FrameSplitter::new()),
            counters: LinkCounters::default(),
            splitter_seen: SplitterStats::default(),
            signing: options.signing.as_ref().and_then(SigningState::new),
            options,
        }
    }

    fn accepts_in(&self, header: &FrameHeader) -> bool {
        self.filter_in_open || self.options.filter_in.accepts(header)
    }

    fn accepts_out(&self, header: &FrameHeader) -> bool {
        self.filter_out_open || self.options.filter_out.accepts(header)
    }
}

/// The routing table and the decision logic. `repr(C)`: what every frame reads comes first,
/// together (see [`LinkState`]).
#[derive(Debug)]
#[repr(C)]
pub struct RouterCore {
    table: &'static MessageTable,
    links: BTreeMap<LinkId, LinkState>,
    /// (sysid, compid) -> links it was heard on, with the time it was last heard there.
    routes: BTreeMap<(u8, u8), Vec<(LinkId, Instant)>>,
    transmits: VecDeque<Transmit>,
    /// Buffers of recycled transmits, reused for the next frames (at most [`SPARE_BUFFERS`]).
    spare_frames: Vec<Vec<u8>>,
    spare_destinations: Vec<Vec<LinkId>>,
    /// The links a frame may go to, while it is being routed (kept for its capacity).
    candidates: Vec<LinkId>,
    /// `options.dedup_window` is not zero.
    dedup_on: bool,
    /// Sequence number of the router's own STATUSTEXT frames.
    statustext_seq: u8,
    next_id: u32,
    trust: Trust,
    dedup: Dedup,
    options: RouterOptions,
}

/// Recycled buffers kept for reuse: more than the transmits one datagram or chunk yields.
const SPARE_BUFFERS: usize = 64;

impl RouterCore {
    pub fn new(options: RouterOptions, table: &'static MessageTable) -> Self {
        RouterCore {
            dedup_on: !options.dedup_window.is_zero(),
            dedup: Dedup::new(options.dedup_window),
            trust: Trust::new(options.trust.clone()),
            statustext_seq: 0,
            options,
            table,
            links: BTreeMap::new(),
            routes: BTreeMap::new(),
            next_id: 0,
            transmits: VecDeque::new(),
            spare_frames: Vec::new(),
            spare_destinations: Vec::new(),
            candidates: Vec::new(),
        }
    }

    /// Adds a link (up from the start) and returns its id.
    pub fn add_link(&mut self, options: LinkOptions) -> LinkId {
        let id = LinkId(self.next_id);
        self.next_id += 1;
        self.links.insert(id, LinkState::new(options));
        id
    }

    /// Removes a link and everything learned on it.
    pub fn remove_link(&mut self, id: LinkId) {
        self.links.remove(&id);
        self.trust.forget_link(id);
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
                if let Some(splitter) = link.splitter.as_mut() {
                    splitter.clear();
                }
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
        self.links.get(&id).and_then(|l| l.splitter.as_ref()).map(FrameSplitter::scanner_steps)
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
    /// queue, or its UDP socket's buffer, was full: the link floods faster than the router reads).
    pub fn count_rx_overflow(&mut self, id: LinkId, chunks: u64) {
        if let Some(link) = self.links.get_mut(&id) {
            link.counters.rx_overflow += chunks;
        }
    }

    /// A datagram received on `id` was longer than the receive buffer and lost its tail.
    pub fn count_rx_truncated(&mut self, id: LinkId) {
        if let Some(link) = self.links.get_mut(&id) {
            link.counters.rx_truncated += 1;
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
    pub fn handle_frame(&mut self, now: Instant, from: LinkId, bytes: &[u8]) -> Decision {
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
    pub fn handle_bytes(&mut self, now: Instant, from: LinkId, bytes: &[u8], end_of_input: bool) {
        let Some(link) = self.links.get_mut(&from) else {
            return;
        };
        let Some(mut splitter) = link.splitter.take() else {
            return;
        };
        // Whole frames at the head of the input are routed where they lie; the rest goes
        // through the splitter's buffer.
        let mut rest = bytes;
        while let Some(frame) = splitter.take_in_place(self.table, rest) {
            rest = &rest[frame.bytes().len()..];
            self.route_and_queue(now, from, &frame);
        }
        splitter.push(rest);
        while let Some(frame) = splitter.next_frame(self.table, end_of_input) {
            self.route_and_queue(now, from, &frame);
        }
        if let Some(link) = self.links.get_mut(&from) {
            let stats = splitter.stats();
            let seen = link.splitter_seen;
            // (Written only when they moved: the frame count moves with every frame.)
            if (stats.bad_crc, stats.garbage_bytes) != (seen.bad_crc, seen.garbage_bytes) {
                link.counters.bad_crc += stats.bad_crc - seen.bad_crc;
                link.counters.garbage_bytes += stats.garbage_bytes - seen.garbage_bytes;
                link.splitter_seen = stats;
            }
            link.splitter = Some(splitter);
        }
    }

    /// Routes one frame of link `from` and queues the decision with a copy of its bytes.
    fn route_and_queue(&mut self, now: Instant, from: LinkId, frame: &Frame<'_>) {
        let (verdict, mut destinations) = self.route(now, from, frame);
        let signed = self.sign_own(now, from, frame, &mut destinations);
        let mut bytes = self.spare_frames.pop().unwrap_or_default();
        bytes.extend_from_slice(frame.bytes());
        self.transmits.push_back(Transmit { frame: bytes, from, verdict, destinations, signed });
    }

    /// The next decision queued by [`RouterCore::handle_bytes`], oldest first.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transmits.pop_front()
    }

    /// Takes back a transmit the I/O side is done with, to reuse its buffers.
    pub fn recycle(&mut self, transmit: Transmit) {
        let Transmit { mut frame, mut destinations, .. } = transmit;
        if self.spare_frames.len() < SPARE_BUFFERS {
            frame.clear();
            self.spare_frames.push(frame);
        }
        if self.spare_destinations.len() < SPARE_BUFFERS && destinations.capacity() > 0 {
            destinations.clear();
            self.spare_destinations.push(destinations);
        }
    }

    /// When [`RouterCore::handle_timeout`] must next be called: the moment the oldest frame the
    /// dedup window remembers falls out of it. `None` with nothing to forget (dedup off or empty).
    /// Routing decisions never wait on it: a late call only keeps memory a little longer.
    pub fn poll_timeout(&self) -> Option<Instant> {
        // (The flag is on the line every frame reads; the dedup state is not.)
        if !self.dedup_on {
            return None;
        }
        self.dedup.next_expiry()
    }

    /// Does what was due at `now`: forgets the frames that left the dedup window.
    pub fn handle_timeout(&mut self, now: Instant) {
        self.dedup.expire(now);
    }

    /// The decision for one valid frame; updates the table and the counters.
    fn route(&mut self, now: Instant, from: LinkId, frame: &Frame<'_>) -> (Verdict, Vec<LinkId>) {
        let header = *frame.header();
        let source = (header.sysid, header.compid);
        let Some(link) = self.links.get_mut(&from) else {
            return (Verdict::NoRoute, Vec::new());
        };
        link.counters.rx_frames += 1;
        link.counters.rx_bytes += frame.bytes().len() as u64;
        link.counters.unchecked += u64::from(!frame.is_checked());
        let from_local = link.local;
        let clock_at_start = self.options.signing_clock_at_start;
        if let Some(Err(drop)) = link
            .signing
            .as_mut()
            .map(|s| s.check_incoming(frame.bytes(), signing_clock(clock_at_start, now)))
        {
            link.counters.count_signature_drop(drop);
            link.counters.rx_dropped += 1;
            return (Verdict::Signature(drop), Vec::new());
        }
        let permitted =
            if from_local { Ok(()) } else { self.trust.permits(&link.options.trust, &header) };
        let verdict = if !link.accepts_in(&header) {
            Some(Verdict::Filtered)
        } else if !frame.is_checked() && !self.options.forward_unknown {
            Some(Verdict::Unknown)
        } else if !from_local && self.heard_on_local_link(source) {
            Some(Verdict::Loop)
        } else if let Err(refusal) = permitted {
            Some(Verdict::Untrusted(refusal))
        } else if self.dedup_on && self.dedup.is_duplicate(now, frame.bytes()) {
            Some(Verdict::Duplicate)
        } else {
            None
        };
        if let Some(verdict) = verdict {
            self.count_rx_drop(from);
            if let Verdict::Untrusted(refusal) = verdict {
                if let Some(link) = self.links.get_mut(&from) {
                    link.counters.not_permitted += 1;
                }
                self.warn_refused(now, from, &header, refusal);
            }
            return (verdict, Vec::new());
        }
        match self.trust.claim(now, from, source, frame.is_checked()) {
            Err(Refusal::Impostor { pinned }) => {
                if let Some(link) = self.links.get_mut(&from) {
                    link.counters.rx_dropped += 1;
                    link.counters.impostor += 1;
                }
                let refusal = Refusal::Impostor { pinned };
                self.warn_refused(now, from, &header, refusal);
                return (Verdict::Untrusted(refusal), Vec::new());
            }
            Ok(Some(previous)) => {
                tracing::info!(
                    source = ?source,
                    from = self.link_name(previous).unwrap_or("?"),
                    to = self.link_name(from).unwrap_or("?"),
                    "route moved after its link went silent"
                );
                if let Some(heard) = self.routes.get_mut(&source) {
                    heard.retain(|&(link, _)| link != previous);
                }
            }
            Ok(None) | Err(_) => {}
        }
        // Only checksum-verified frames teach the table (an unchecked header may be noise).
        if frame.is_checked() {
            self.learn(now, from, source);
        }
        let mut candidates = std::mem::take(&mut self.candidates);
        candidates.clear();
        match frame.target() {
            Some(target) if target.system != 0 => {
                self.links_for_target(target.system, target.component, &mut candidates);
                if candidates.is_empty() {
                    self.candidates = candidates;
                    self.count_rx_drop(from);
                    return (Verdict::NoRoute, Vec::new());
                }
                // A target heard only on the incoming link already had the frame: nothing to do.
            }
            _ => candidates.extend(self.links.keys().copied()),
        }
        let source_links = self.routes.get(&source).map_or(&[][..], Vec::as_slice);
        let mut destinations = self.spare_destinations.pop().unwrap_or_default();
        for &id in &candidates {
            if id == from || source_links.iter().any(|&(link, _)| link == id) {
                continue;
            }
            let Some(link) = self.links.get_mut(&id) else { continue };
            if !link.up || !link.accepts_out(&header) {
                link.counters.tx_dropped += u64::from(!link.up);
                continue;
            }
            link.counters.tx_frames += 1;
            link.counters.tx_bytes += frame.bytes().len() as u64;
            destinations.push(id);
        }
        self.candidates = candidates;
        (Verdict::Forwarded, destinations)
    }

    /// A refused frame's rate-limited WARN and STATUSTEXT to the ground stations (the refusal is
    /// counted by the caller; the rate limit is per kind, see `trust`).
    fn warn_refused(&mut self, now: Instant, from: LinkId, header: &FrameHeader, refusal: Refusal) {
        let Some(alert) = self.trust.alert(now, from, header, refusal) else {
            return;
        };
        let link_name = self.link_name(from).unwrap_or("?").to_string();
        match refusal {
            Refusal::Impostor { pinned } => tracing::warn!(
                source = ?alert.source,
                claimant = %link_name,
                pinned = self.link_name(pinned).unwrap_or("?"),
                suppressed = alert.suppressed,
                "another link claims a pinned system/component: its frames are dropped"
            ),
            Refusal::CommandNotAllowed | Refusal::SensorNotAllowed => tracing::warn!(
                source = ?alert.source,
                link = %link_name,
                msg_id = alert.msg_id,
                suppressed = alert.suppressed,
                "refused {refusal:?}: the link may not send this as this system/component"
            ),
        }
        self.queue_alert(now, &alert, &link_name);
    }

    /// Queues the router's STATUSTEXT about `alert` for the ground-station links (every other
    /// outside link if none is marked as one), signed where the link signs.
    fn queue_alert(&mut self, now: Instant, alert: &Alert, link_name: &str) {
        let Some(bytes) = crate::trust::statustext_frame(
            self.trust.options().statustext_source,
            self.statustext_seq,
            &alert.text(link_name),
        ) else {
            return;
        };
        self.statustext_seq = self.statustext_seq.wrapping_add(1);
        let pinned = match alert.refusal {
            Refusal::Impostor { pinned } => Some(pinned),
            Refusal::CommandNotAllowed | Refusal::SensorNotAllowed => None,
        };
        let outside = |l: &LinkState| l.up && !l.local;
        let mut destinations: Vec<LinkId> = self
            .links
            .iter()
            .filter(|(_, l)| outside(l) && l.options.trust.ground_station)
            .map(|(&id, _)| id)
            .collect();
        if destinations.is_empty() {
            destinations = self
                .links
                .iter()
                .filter(|(&id, l)| outside(l) && Some(id) != pinned && id != alert.link)
                .map(|(&id, _)| id)
                .collect();
        }
        let Ok(frame) = Frame::parse(&bytes, self.table) else { return };
        for id in &destinations {
            if let Some(link) = self.links.get_mut(id) {
                link.counters.tx_frames += 1;
                link.counters.tx_bytes += bytes.len() as u64;
            }
        }
        let signed = self.sign_own(now, ROUTER_ITSELF, &frame, &mut destinations);
        self.transmits.push_back(Transmit {
            frame: bytes,
            from: ROUTER_ITSELF,
            verdict: Verdict::Forwarded,
            destinations,
            signed,
        });
    }

    /// Signed copies of a frame the companion itself sent (from a local link, or the router's
    /// own) for each destination link that signs. The router never signs forwarded frames. A
    /// destination that signs but cannot take this frame signed (MAVLink 1, unknown message) is
    /// removed and counted as a tx drop.
    fn sign_own(
        &mut self,
        now: Instant,
        from: LinkId,
        frame: &Frame<'_>,
        destinations: &mut Vec<LinkId>,
    ) -> Vec<(LinkId, Arc<[u8]>)> {
        let own = from == ROUTER_ITSELF || self.links.get(&from).is_some_and(|l| l.local);
        if !own {
            return Vec::new();
        }
        let clock = signing_clock(self.options.signing_clock_at_start, now);
        let crc_extra = self.table.get(frame.header().msg_id).map(|info| info.crc_extra);
        let mut signed = Vec::new();
        destinations.retain(|id| {
            let Some(link) = self.links.get_mut(id) else { return true };
            let Some(signing) = link.signing.as_mut() else { return true };
            match crc_extra.and_then(|extra| signing.sign_own(frame.bytes(), extra, clock)) {
                Some(copy) => {
                    link.counters.tx_bytes += (copy.len() - frame.bytes().len()) as u64;
                    signed.push((*id, copy));
                    true
                }
                None => {
                    link.counters.tx_frames = link.counters.tx_frames.saturating_sub(1);
                    link.counters.tx_bytes =
                        link.counters.tx_bytes.saturating_sub(frame.bytes().len() as u64);
                    link.counters.tx_dropped += 1;
                    false
                }
            }
        });
        signed
    }

    /// The link `source` is pinned to by the trust rules, if pinning is on and it was heard.
    pub fn pinned_link(&self, source: (u8, u8)) -> Option<LinkId> {
        self.trust.pinned_link(source)
    }

    fn count_rx_drop(&mut self, from: LinkId) {
        if let Some(link) = self.links.get_mut(&from) {
            link.counters.rx_dropped += 1;
        }
    }

    fn learn(&mut self, now: Instant, from: LinkId, source: (u8, u8)) {
        let heard = self.routes.entry(source).or_default();
        match heard.iter_mut().find(|(link, _)| *link == from) {
            Some(entry) => entry.1 = now,
            None => heard.push((from, now)),
        }
    }

    fn heard_on_local_link(&self, source: (u8, u8)) -> bool {
        self.routes.get(&source).is_some_and(|heard| {
            heard.iter().any(|(id, _)| self.links.get(id).is_some_and(|l| l.local))
        })
    }

    /// Links that lead to the target: for each matching (sysid, compid), the link it was heard on
    /// most recently, into `links` (empty). Component 0 matches every component of the system.
    fn links_for_target(&self, system: u8, component: u8, links: &mut Vec<LinkId>) {
        let range = if component == 0 {
            (system, 0)..=(system, u8::MAX)
        } else {
            (system, component)..=(system, component)
        };
        links.extend(
            self.routes
                .range(range)
                .filter_map(|(_, heard)| heard.iter().max_by_key(|(_, at)| *at).map(|&(l, _)| l)),
        );
        links.sort_unstable();
        links.dedup();
    }
}

/// The signing clock at core time `now`: `at_start` plus `now` in 10 us units (capped to 48 bits).
fn signing_clock(at_start: u64, now: Instant) -> u64 {
    let micros = now.since_epoch().as_micros();
    let units = u64::try_from(micros / MICROS_PER_SIGNING_UNIT).unwrap_or(u64::MAX);
    at_start.saturating_add(units).min(propsonar_dialect::signing::MAX_TIMESTAMP)
}
