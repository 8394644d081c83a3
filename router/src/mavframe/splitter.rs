//! Cuts a byte stream (serial, TCP) or a datagram (UDP) into whole MAVLink frames, sans-IO.
//!
//! Resynchronisation: a candidate that fails is skipped by one byte only, so line noise costs only
//! the frames it damaged; an incomplete candidate is not waited for when a whole checked frame
//! already lies inside it (a false start must not hold back the frames behind it). Unknown message ids cannot be checksummed (no crc_extra); they are passed
//! on unchecked as mavlink-router does, but only if no checked frame starts inside them and the next
//! byte starts a frame (or the input ends there), so a false start cannot swallow real frames.

use super::{Frame, FrameError, FrameHeader, MessageInfo, MessageTable, MAGIC_V1, MAGIC_V2};

/// Counters of one splitter since it was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplitterStats {
    /// Frames handed out (checked and unchecked).
    pub frames: u64,
    /// Frames handed out whose message id is not in the dialect (checksum not verified).
    pub unchecked: u64,
    /// Candidates with a known message id whose checksum failed.
    pub bad_crc: u64,
    /// Bytes skipped while looking for a frame start.
    pub garbage_bytes: u64,
}

/// What the bytes at a magic byte turned out to be.
enum Candidate {
    Accept { len: usize, header: FrameHeader, info: Option<MessageInfo> },
    NeedMore,
    Reject { bad_crc: bool },
}

/// A known-id frame starting at some byte: valid, invalid, or not all there yet.
enum Inner {
    Valid,
    Invalid,
    NeedMore,
}

/// Reassembles frames from bytes that arrive in arbitrary pieces.
#[derive(Debug, Default)]
pub struct FrameSplitter {
    buf: Vec<u8>,
    start: usize,
    stats: SplitterStats,
}

fn is_magic(byte: u8) -> bool {
    byte == MAGIC_V1 || byte == MAGIC_V2
}

impl FrameSplitter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes. Frames handed out before are no longer borrowed, so this may compact.
    pub fn push(&mut self, data: &[u8]) {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(data);
    }

    /// Drops buffered bytes (after a link was closed and reopened, the old tail is stale).
    pub fn clear(&mut self) {
        self.stats.garbage_bytes += self.pending() as u64;
        self.buf.clear();
        self.start = 0;
    }

    /// Bytes buffered but not yet handed out or skipped.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    pub fn stats(&self) -> SplitterStats {
        self.stats
    }

    /// The next whole frame, or `None` when more bytes are needed. With `end_of_input` (the end of a
    /// datagram), an incomplete tail is not waited for: it is skipped after the frames inside it.
    pub fn next_frame(&mut self, table: &MessageTable, end_of_input: bool) -> Option<Frame<'_>> {
        loop {
            let data = &self.buf[self.start..];
            let Some(skip) = data.iter().position(|&b| is_magic(b)) else {
                self.stats.garbage_bytes += data.len() as u64;
                self.start = self.buf.len();
                return None;
            };
            self.stats.garbage_bytes += skip as u64;
            self.start += skip;
            match candidate(&self.buf[self.start..], table, end_of_input) {
                Candidate::Accept { len, header, info } => {
                    self.stats.frames += 1;
                    self.stats.unchecked += u64::from(info.is_none());
                    let at = self.start;
                    self.start += len;
                    return Some(Frame::new_unchecked(&self.buf[at..at + len], header, info));
                }
                Candidate::NeedMore => return None,
                Candidate::Reject { bad_crc } => {
                    self.stats.bad_crc += u64::from(bad_crc);
                    self.stats.garbage_bytes += 1;
                    self.start += 1;
                }
            }
        }
    }
}

/// Judges the bytes starting at a magic byte.
fn candidate(data: &[u8], table: &MessageTable, end_of_input: bool) -> Candidate {
    // Waiting for the rest of a candidate is pointless when a whole checked frame already sits
    // inside what it would cover: the candidate is a false start in line noise.
    let wait_or_reject = if end_of_input || checked_frame_inside(data, table) {
        Candidate::Reject { bad_crc: false }
    } else {
        Candidate::NeedMore
    };
    let header = match FrameHeader::parse(data) {
        Ok(header) => header,
        Err(FrameError::Truncated { .. }) => return wait_or_reject,
        Err(_) => return Candidate::Reject { bad_crc: false },
    };
    let len = header.frame_len();
    let Some(frame) = data.get(..len) else {
        return wait_or_reject;
    };
    if let Some(info) = table.get(header.msg_id) {
        return if header.crc_matches(frame, info.crc_extra) {
            Candidate::Accept { len, header, info: Some(info) }
        } else {
            Candidate::Reject { bad_crc: true }
        };
    }
    // Unknown id: a checked frame starting inside the span wins over this unchecked one.
    for inner_start in (1..len).filter(|&i| is_magic(data[i])) {
        match inner_known_frame(&data[inner_start..], table) {
            Inner::Valid => return Candidate::Reject { bad_crc: false },
            Inner::NeedMore if !end_of_input => return Candidate::NeedMore,
            Inner::NeedMore | Inner::Invalid => {}
        }
    }
    match data.get(len) {
        Some(&next) if !is_magic(next) => Candidate::Reject { bad_crc: false },
        _ => Candidate::Accept { len, header, info: None },
    }
}

/// Whether a complete checksum-valid frame with a known id starts anywhere after `data[0]`.
fn checked_frame_inside(data: &[u8], table: &MessageTable) -> bool {
    (1..data.len())
        .filter(|&i| is_magic(data[i]))
        .any(|i| matches!(inner_known_frame(&data[i..], table), Inner::Valid))
}

/// Whether a checksum-valid frame with a known message id starts at `data[0]`.
fn inner_known_frame(data: &[u8], table: &MessageTable) -> Inner {
    let header = match FrameHeader::parse(data) {
        Ok(header) => header,
        Err(FrameError::Truncated { .. }) => return Inner::NeedMore,
        Err(_) => return Inner::Invalid,
    };
    let Some(info) = table.get(header.msg_id) else {
        return Inner::Invalid;
    };
    match data.get(..header.frame_len()) {
        None => Inner::NeedMore,
        Some(frame) if header.crc_matches(frame, info.crc_extra) => Inner::Valid,
        Some(_) => Inner::Invalid,
    }
}
