//! A resynchronising scanner that cuts an arbitrary byte stream (UART, TCP, UDP datagrams) into
//! checked MAVLink frames, allocation-free and linear: whatever the bytes, every offset is
//! CRC-checked at most once, so the work is at most [`MAX_STEPS_PER_BYTE`] steps per byte received.
//! A candidate whose header is impossible (unsupported flags, a MAVLink 1 payload length other
//! than its message's, a MAVLink 2 one beyond its message's maximum) is rejected before any checksum: a flood of magic bytes costs a couple of
//! steps per byte, not a frame's checksum per byte.
//!
//! How it stays linear: the window never holds more than two frames' worth of unresolved bytes; a
//! candidate (magic byte) that fails its header or checksum is dropped by one byte; offsets inside a
//! pending candidate that were already judged (the "probe", used to spot false starts) are never
//! checksummed again when they become the head.

use crate::frame::MAX_FRAME_LEN;
use crate::frame_view::{
    crc_matches, is_magic, payload_len_possible, CrcExtras, Frame, FrameError, Header,
};

/// Scanner buffer: twice the largest unresolved window (a pending candidate plus one candidate
/// starting inside it), so compaction copies at most one byte per byte received.
pub const SCAN_BUF_LEN: usize = 4 * MAX_FRAME_LEN;

/// Bound on [`Scanner::steps`] per byte received: one checksum of at most one frame per offset,
/// plus a few byte inspections (looking for a magic byte, probing, the header).
pub const MAX_STEPS_PER_BYTE: u64 = MAX_FRAME_LEN as u64 + 4;

/// What the scanner does with candidates it cannot checksum or that look like false starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanPolicy {
    /// Hand out frames whose message id the dialect lacks, unverified, when cleanly framed: no
    /// checked frame starts inside them and a magic byte (or the end of input) follows. Routers
    /// do (mavlink-router forwards them); a decoder cannot use them.
    pub accept_unknown: bool,
    /// Do not wait for the rest of a candidate when a whole checked frame already starts inside
    /// it: the candidate is a false start in line noise, and must not hold the real frame back.
    /// Inner candidates are judged in order, each once.
    pub preempt_false_starts: bool,
}

impl ScanPolicy {
    /// Known messages only; a pending candidate is waited for (or given up by end of input).
    pub const DECODER: Self = Self { accept_unknown: false, preempt_false_starts: false };
    /// What a router wants: unknown ids pass unverified, false starts never hold frames back.
    pub const ROUTER: Self = Self { accept_unknown: true, preempt_false_starts: true };
}

/// Why a candidate (the bytes at a magic byte) was dropped; the scanner resumed one byte later.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// MAVLink 2 incompatibility flags other than "signed".
    UnsupportedFlags {
        /// The flags byte.
        flags: u8,
    },
    /// Message id outside the dialect (and the policy does not accept unknown ids).
    UnknownMessage {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Known message id, payload length impossible for it (checked before the checksum).
    BadLength {
        /// Message id in the header.
        msg_id: u32,
        /// Payload length in the header.
        payload_len: u8,
    },
    /// Known message id, checksum wrong.
    BadCrc {
        /// Message id in the header.
        msg_id: u32,
    },
    /// A checked frame starts inside the candidate (only with `preempt_false_starts`, or for an
    /// unknown id with `accept_unknown`).
    FalseStart,
    /// Unknown id not followed by a magic byte: not cleanly framed (only with `accept_unknown`).
    UnframedUnknown {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Still incomplete at the end of input (datagram end, [`Scanner::next`] with `end_of_input`).
    Incomplete,
}

/// Counters since the scanner was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScannerStats {
    /// Frames handed out (checked and unverified).
    pub frames: u64,
    /// Frames handed out unverified (unknown message id).
    pub unchecked: u64,
    /// Bytes skipped while looking for a magic byte.
    pub skipped_bytes: u64,
    /// Candidates rejected with [`Rejection::BadCrc`].
    pub bad_crc: u64,
    /// Candidates rejected with [`Rejection::BadLength`].
    pub bad_length: u64,
    /// Candidates rejected with [`Rejection::UnknownMessage`].
    pub unknown_message: u64,
    /// Candidates rejected with [`Rejection::UnsupportedFlags`].
    pub unsupported_flags: u64,
    /// Candidates rejected with [`Rejection::FalseStart`] or [`Rejection::UnframedUnknown`].
    pub false_starts: u64,
    /// Candidates rejected with [`Rejection::Incomplete`].
    pub incomplete: u64,
}

impl ScannerStats {
    /// Every byte dropped so far: skipped bytes plus one per rejected candidate.
    pub const fn garbage_bytes(&self) -> u64 {
        self.skipped_bytes
            + self.bad_crc
            + self.bad_length
            + self.unknown_message
            + self.unsupported_flags
            + self.false_starts
            + self.incomplete
    }
}

/// Where a frame found by [`Scanner::poll`] lies; valid until the next `push` or `poll`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSpan {
    start: usize,
    len: usize,
}

/// One result of [`Scanner::poll`], owning nothing (see [`Scanner::frame`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanEvent {
    /// A frame at `span`; `checked` is false for an unknown id passed unverified.
    Frame {
        /// Where it is in the scanner's buffer.
        span: FrameSpan,
        /// Whether its checksum was verified.
        checked: bool,
    },
    /// A candidate dropped.
    Rejected(Rejection),
}

/// One result of [`Scanner::next`], borrowing the frame's bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scanned<'a> {
    /// A whole frame; `checked` is false for an unknown id passed unverified.
    Frame {
        /// The frame (exactly its bytes).
        frame: Frame<&'a [u8]>,
        /// Whether its checksum was verified.
        checked: bool,
    },
    /// A candidate dropped.
    Rejected(Rejection),
}

/// What the head of the window is.
enum Step {
    NeedMore,
    Accept { len: usize, checked: bool },
    Reject(Rejection),
}

/// Result of probing offsets inside a candidate for a checked frame.
enum Probe {
    /// A whole checked frame starts at `self.probe`.
    Found,
    /// No checked frame starts at any offset up to the limit.
    Clear,
    /// An inner candidate is waiting for bytes.
    NeedMore,
}

/// One inner candidate, judged.
enum Judged {
    Valid,
    Invalid,
    NeedMore,
}

/// The scanner: push bytes, then take events with [`Scanner::next`] (or [`Scanner::poll`]) until
/// `None`; then push more. After `None` at least [`MAX_FRAME_LEN`] bytes always fit.
#[derive(Debug, Clone)]
pub struct Scanner {
    buf: [u8; SCAN_BUF_LEN],
    /// The head (first unresolved byte) and the end of the bytes pushed.
    start: usize,
    end: usize,
    /// Offsets in `probe_lo..probe` are known to start no checked frame.
    probe_lo: usize,
    probe: usize,
    /// A whole checked frame starts at `probe` (verified).
    probe_valid: bool,
    policy: ScanPolicy,
    stats: ScannerStats,
    steps: u64,
}

impl Scanner {
    /// An empty scanner.
    pub const fn new(policy: ScanPolicy) -> Self {
        Self {
            buf: [0; SCAN_BUF_LEN],
            start: 0,
            end: 0,
            probe_lo: 0,
            probe: 0,
            probe_valid: false,
            policy,
            stats: ScannerStats {
                frames: 0,
                unchecked: 0,
                skipped_bytes: 0,
                bad_crc: 0,
                bad_length: 0,
                unknown_message: 0,
                unsupported_flags: 0,
                false_starts: 0,
                incomplete: 0,
            },
            steps: 0,
        }
    }

    /// Counters so far.
    pub const fn stats(&self) -> ScannerStats {
        self.stats
    }

    /// Work done so far: bytes inspected plus bytes checksummed (for linearity tests and benches).
    pub const fn steps(&self) -> u64 {
        self.steps
    }

    /// The policy this scanner was made with.
    pub const fn policy(&self) -> ScanPolicy {
        self.policy
    }

    /// Bytes pushed and not yet handed out or dropped.
    pub const fn pending(&self) -> usize {
        self.end - self.start
    }

    /// Drops the pending bytes (a link closed and reopened), counting them as skipped.
    pub fn clear(&mut self) {
        self.stats.skipped_bytes += self.pending() as u64;
        self.start = 0;
        self.end = 0;
        self.reset_probe();
    }

    /// Appends as much of `input` as fits and returns how many bytes were taken. After
    /// [`Scanner::next`] returned `None` at least [`MAX_FRAME_LEN`] bytes fit.
    pub fn push(&mut self, input: &[u8]) -> usize {
        if input.is_empty() {
            return 0;
        }
        if self.end + input.len() > SCAN_BUF_LEN && self.start > 0 {
            self.compact();
        }
        if self.end == SCAN_BUF_LEN {
            // Unreachable when events are drained between pushes; dropping the oldest byte keeps
            // the scanner total (progress guaranteed) rather than stuck.
            self.stats.skipped_bytes += 1;
            self.start += 1;
            self.compact();
        }
        let n = input.len().min(SCAN_BUF_LEN - self.end);
        self.buf[self.end..self.end + n].copy_from_slice(&input[..n]);
        self.end += n;
        n
    }

    /// Input that begins with a whole checked frame while nothing is pending (a datagram, or a
    /// stream read that starts on a frame boundary): that frame's length, counted (steps and
    /// counters) exactly as [`Scanner::push`] and [`Scanner::poll`] would count it, but without
    /// copying it into the scanner. `None`, with nothing counted, when bytes are pending or the
    /// head is anything else (then push the input as usual). Taking frames this way and pushing
    /// the rest yields the same events, counters and steps as pushing everything (a test
    /// checks): an empty scanner hands out a checked frame at its head at once, whatever the
    /// policy; the frames just skip the copy and the scanner's buffer, which a router at 1k
    /// frames/s reads with cold caches.
    pub fn take_checked_in_place<E: CrcExtras + ?Sized>(
        &mut self,
        extras: &E,
        input: &[u8],
    ) -> Option<usize> {
        if self.start != self.end || !input.first().copied().is_some_and(is_magic) {
            return None;
        }
        let header = Header::parse(input).ok()?;
        let crc_extra = extras.crc_extra(header.msg_id)?;
        if !payload_len_possible(extras, &header) {
            return None;
        }
        let len = header.frame_len();
        let frame = input.get(..len)?;
        if !crc_matches(&header, frame, crc_extra) {
            return None;
        }
        // What `step` counts for it: the magic byte found at once, one checksum over the frame.
        self.steps += 1 + len as u64;
        self.stats.frames += 1;
        Some(len)
    }

    /// The next event from the bytes pushed, or `None` when more bytes are needed. With
    /// `end_of_input` nothing is waited for: the call that returns `None` leaves the buffer empty.
    pub fn next<E: CrcExtras + ?Sized>(
        &mut self,
        extras: &E,
        end_of_input: bool,
    ) -> Option<Scanned<'_>> {
        Some(match self.poll(extras, end_of_input)? {
            ScanEvent::Frame { span, checked } => {
                let frame = Frame::new_unchecked(&self.buf[span.start..span.start + span.len]);
                Scanned::Frame { frame, checked }
            }
            ScanEvent::Rejected(rejection) => Scanned::Rejected(rejection),
        })
    }

    /// Like [`Scanner::next`] without borrowing the scanner; read the frame with
    /// [`Scanner::frame`].
    pub fn poll<E: CrcExtras + ?Sized>(
        &mut self,
        extras: &E,
        end_of_input: bool,
    ) -> Option<ScanEvent> {
        match self.step(extras, end_of_input) {
            Step::NeedMore => None,
            Step::Accept { len, checked } => {
                let span = FrameSpan { start: self.start, len };
                self.start += len;
                self.stats.frames += 1;
                self.stats.unchecked += u64::from(!checked);
                Some(ScanEvent::Frame { span, checked })
            }
            Step::Reject(rejection) => {
                let counter = match rejection {
                    Rejection::UnsupportedFlags { .. } => &mut self.stats.unsupported_flags,
                    Rejection::UnknownMessage { .. } => &mut self.stats.unknown_message,
                    Rejection::BadCrc { .. } => &mut self.stats.bad_crc,
                    Rejection::BadLength { .. } => &mut self.stats.bad_length,
                    Rejection::FalseStart | Rejection::UnframedUnknown { .. } => {
                        &mut self.stats.false_starts
                    }
                    Rejection::Incomplete => &mut self.stats.incomplete,
                };
                *counter += 1;
                self.start += 1;
                Some(ScanEvent::Rejected(rejection))
            }
        }
    }

    /// The frame of a span from the latest [`Scanner::poll`]; `None` for a stale span.
    pub fn frame(&self, span: FrameSpan) -> Option<Frame<&[u8]>> {
        let bytes = self.buf.get(span.start..span.start.checked_add(span.len)?)?;
        Frame::new_len_checked(bytes).ok()
    }

    fn reset_probe(&mut self) {
        self.probe_lo = self.start + 1;
        self.probe = self.start + 1;
        self.probe_valid = false;
    }

    /// Moves the pending bytes to the front of the buffer.
    fn compact(&mut self) {
        let shift = self.start;
        self.buf.copy_within(self.start..self.end, 0);
        self.end -= shift;
        self.start = 0;
        self.probe_lo = self.probe_lo.saturating_sub(shift);
        self.probe = self.probe.saturating_sub(shift);
        if self.probe <= self.start {
            self.reset_probe();
        }
    }

    /// Judges the candidate at the head of the window.
    fn step<E: CrcExtras + ?Sized>(&mut self, extras: &E, end_of_input: bool) -> Step {
        let skip = self.buf[self.start..self.end]
            .iter()
            .position(|&b| is_magic(b))
            .unwrap_or(self.end - self.start);
        self.steps += skip as u64 + 1;
        self.stats.skipped_bytes += skip as u64;
        self.start += skip;
        if self.start == self.end {
            return Step::NeedMore;
        }
        if self.probe <= self.start {
            self.reset_probe();
        }
        if self.start == self.probe && self.probe_valid {
            // Verified while probing: hand it out without a second checksum.
            let len = Header::parse(&self.buf[self.start..self.end]).map_or(1, |h| h.frame_len());
            return Step::Accept { len, checked: true };
        }
        let judged_before = self.probe_lo <= self.start && self.start < self.probe;
        let header = match Header::parse(&self.buf[self.start..self.end]) {
            Ok(header) => header,
            Err(FrameError::UnsupportedFlags(flags)) => {
                return Step::Reject(Rejection::UnsupportedFlags { flags })
            }
            // Truncated (BadMagic cannot happen at a magic byte).
            Err(_) => return self.wait_or_give_up(extras, end_of_input),
        };
        let len = header.frame_len();
        let avail = self.end - self.start;
        match extras.crc_extra(header.msg_id) {
            Some(_) if !payload_len_possible(extras, &header) => {
                let (msg_id, payload_len) = (header.msg_id, header.payload_len);
                Step::Reject(Rejection::BadLength { msg_id, payload_len })
            }
            Some(crc_extra) => {
                if avail < len {
                    return self.wait_or_give_up(extras, end_of_input);
                }
                let msg_id = header.msg_id;
                if judged_before {
                    // The probe checksummed this offset already and found no checked frame.
                    return Step::Reject(Rejection::BadCrc { msg_id });
                }
                self.steps += len as u64;
                if crc_matches(&header, &self.buf[self.start..self.start + len], crc_extra) {
                    Step::Accept { len, checked: true }
                } else {
                    Step::Reject(Rejection::BadCrc { msg_id })
                }
            }
            None if !self.policy.accept_unknown => {
                Step::Reject(Rejection::UnknownMessage { msg_id: header.msg_id })
            }
            None => {
                if avail < len {
                    return self.wait_or_give_up(extras, end_of_input);
                }
                match self.probe_until(extras, self.start + len, end_of_input) {
                    Probe::Found => Step::Reject(Rejection::FalseStart),
                    Probe::NeedMore => Step::NeedMore,
                    Probe::Clear => match self.buf[self.start..self.end].get(len) {
                        Some(&next) if !is_magic(next) => {
                            Step::Reject(Rejection::UnframedUnknown { msg_id: header.msg_id })
                        }
                        _ => Step::Accept { len, checked: false },
                    },
                }
            }
        }
    }

    /// The head is incomplete: give it up at the end of input, or when (policy) a checked frame
    /// already starts inside it; otherwise wait.
    fn wait_or_give_up<E: CrcExtras + ?Sized>(&mut self, extras: &E, end_of_input: bool) -> Step {
        if end_of_input {
            return Step::Reject(Rejection::Incomplete);
        }
        if self.policy.preempt_false_starts
            && matches!(self.probe_until(extras, self.end, false), Probe::Found)
        {
            return Step::Reject(Rejection::FalseStart);
        }
        Step::NeedMore
    }

    /// Advances the probe over offsets after the head, up to `limit`, judging each once.
    fn probe_until<E: CrcExtras + ?Sized>(
        &mut self,
        extras: &E,
        limit: usize,
        end_of_input: bool,
    ) -> Probe {
        loop {
            if self.probe >= limit.min(self.end) {
                return if self.probe >= limit { Probe::Clear } else { Probe::NeedMore };
            }
            if self.probe_valid {
                return Probe::Found;
            }
            self.steps += 1;
            let at = self.probe;
            if !is_magic(self.buf[at]) {
                self.probe += 1;
                continue;
            }
            match self.judge(extras, at) {
                Judged::Valid => {
                    self.probe_valid = true;
                    return Probe::Found;
                }
                Judged::NeedMore if !end_of_input => return Probe::NeedMore,
                Judged::NeedMore | Judged::Invalid => self.probe += 1,
            }
        }
    }

    /// Whether a whole checked frame (known id, good checksum) starts at `at`.
    fn judge<E: CrcExtras + ?Sized>(&mut self, extras: &E, at: usize) -> Judged {
        let data = &self.buf[at..self.end];
        let header = match Header::parse(data) {
            Ok(header) => header,
            Err(FrameError::Truncated { .. }) => return Judged::NeedMore,
            Err(_) => return Judged::Invalid,
        };
        let Some(crc_extra) = extras.crc_extra(header.msg_id) else {
            return Judged::Invalid;
        };
        if !payload_len_possible(extras, &header) {
            return Judged::Invalid;
        }
        let len = header.frame_len();
        let Some(frame) = data.get(..len) else {
            return Judged::NeedMore;
        };
        self.steps += len as u64;
        if crc_matches(&header, frame, crc_extra) {
            Judged::Valid
        } else {
            Judged::Invalid
        }
    }
}
