//! Cuts a byte stream (serial, TCP) or a datagram (UDP) into whole MAVLink frames, sans-IO: an
//! adapter from the dialect's linear [`Scanner`] (router policy) to router [`Frame`]s, which also
//! takes input of any size at once (the scanner itself holds at most a few frames).
//!
//! Resynchronisation (see the scanner): a candidate that fails is skipped by one byte; a false
//! start never holds back a checked frame inside it; unknown message ids pass unchecked only
//! when cleanly framed, as mavlink-router does.

use propsonar_dialect::scanner::{ScanEvent, ScanPolicy, Scanner};

use propsonar_dialect::frame_view::Frame as RawFrame;

use super::{Frame, MessageTable};

/// Counters of one splitter since it was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplitterStats {
    /// Frames handed out (checked and unchecked).
    pub frames: u64,
    /// Frames handed out whose message id is not in the dialect (checksum not verified).
    pub unchecked: u64,
    /// Candidates with a known message id whose checksum failed.
    pub bad_crc: u64,
    /// Bytes skipped while looking for a frame start, or dropped with a rejected candidate.
    pub garbage_bytes: u64,
}

/// Reassembles frames from bytes that arrive in arbitrary pieces.
#[derive(Debug)]
pub struct FrameSplitter {
    scanner: Box<Scanner>,
    /// Input pushed but not yet taken by the scanner, from `input_at`.
    input: Vec<u8>,
    input_at: usize,
    /// Bytes dropped by [`FrameSplitter::clear`] that never reached the scanner.
    cleared_input: u64,
}

impl Default for FrameSplitter {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameSplitter {
    pub fn new() -> Self {
        FrameSplitter {
            scanner: Box::new(Scanner::new(ScanPolicy::ROUTER)),
            input: Vec::new(),
            input_at: 0,
            cleared_input: 0,
        }
    }

    /// Appends received bytes. Frames handed out before are no longer borrowed, so this may compact.
    pub fn push(&mut self, data: &[u8]) {
        if self.input_at == self.input.len() {
            self.input.clear();
            self.input_at = 0;
        }
        if self.input.is_empty() {
            // The common case: the scanner takes everything, nothing is copied twice.
            let taken = self.scanner.push(data);
            self.input.extend_from_slice(&data[taken..]);
        } else {
            self.input.extend_from_slice(data);
        }
    }

    /// Drops buffered bytes (after a link was closed and reopened, the old tail is stale).
    pub fn clear(&mut self) {
        self.cleared_input += (self.input.len() - self.input_at) as u64;
        self.input.clear();
        self.input_at = 0;
        self.scanner.clear();
    }

    /// Bytes buffered but not yet handed out or skipped.
    pub fn pending(&self) -> usize {
        self.scanner.pending() + self.input.len() - self.input_at
    }

    pub fn stats(&self) -> SplitterStats {
        let scan = self.scanner.stats();
        SplitterStats {
            frames: scan.frames,
            unchecked: scan.unchecked,
            bad_crc: scan.bad_crc,
            garbage_bytes: scan.garbage_bytes() + self.cleared_input,
        }
    }

    /// Work done by the scanner (bytes inspected plus bytes checksummed).
    pub fn scanner_steps(&self) -> u64 {
        self.scanner.steps()
    }

    /// The checked frame `input` begins with, taken where it lies (not copied), when nothing is
    /// buffered: the scanner counts it as if pushed ([`Scanner::take_checked_in_place`]).
    /// `None` otherwise: push `input` as usual. A datagram of whole frames goes through here
    /// frame by frame.
    pub fn take_in_place<'d>(
        &mut self,
        table: &MessageTable,
        input: &'d [u8],
    ) -> Option<Frame<'d>> {
        if self.input_at != self.input.len() {
            return None;
        }
        let len = self.scanner.take_checked_in_place(table, input)?;
        let raw = RawFrame::new_unchecked(&input[..len]);
        let info = table.get(raw.msg_id());
        Some(Frame::from_scanned(raw, info))
    }

    /// The next whole frame, or `None` when more bytes are needed. With `end_of_input` (the end of a
    /// datagram), an incomplete tail is not waited for: it is skipped after the frames inside it.
    pub fn next_frame(&mut self, table: &MessageTable, end_of_input: bool) -> Option<Frame<'_>> {
        let (span, checked) = loop {
            let input_left = self.input.len() - self.input_at;
            match self.scanner.poll(table, end_of_input && input_left == 0) {
                Some(ScanEvent::Frame { span, checked }) => break (span, checked),
                Some(ScanEvent::Rejected(_)) => continue,
                None if input_left == 0 => return None,
                None => {
                    let taken = self.scanner.push(&self.input[self.input_at..]);
                    self.input_at += taken;
                }
            }
        };
        let raw = self.scanner.frame(span)?;
        let info = if checked { table.get(raw.msg_id()) } else { None };
        Some(Frame::from_scanned(raw, info))
    }
}
