//! Byte-fed incremental MAVLink v1/v2 decoder: no heap, no I/O traits, a fixed 280-byte buffer.
//! Push bytes as they arrive (UART ISR, socket read); get typed messages or typed errors out.
//! Not a router: it decodes into a dialect's `MavMessage`, it does not forward raw frames.

use core::fmt;
use core::marker::PhantomData;

use mavlink_core::{MavHeader, MavlinkVersion, Message};

use crate::frame::{
    frame_crc, CRC_LEN, HEADER_LEN_V1, HEADER_LEN_V2, IFLAG_SIGNED, MAX_FRAME_LEN, SIGNATURE_LEN,
    STX_V1, STX_V2,
};
use crate::MavMessage;

/// A frame that passed its CRC and parsed into a message.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedFrame<M> {
    /// Sender and sequence number.
    pub header: MavHeader,
    /// Wire version of the frame.
    pub version: MavlinkVersion,
    /// True if the frame carried a MAVLink 2 signature (not verified here: no keys on the sensor).
    pub signed: bool,
    /// The decoded message.
    pub message: M,
}

/// Why bytes did not become a message. The decoder has already resynchronised when it reports one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// A candidate frame of a known message failed its CRC; scanning resumed after its STX.
    BadCrc {
        /// Message id in the (corrupt) header.
        msg_id: u32,
    },
    /// The header names a message this dialect does not know, so its CRC cannot be checked;
    /// scanning resumed after its STX.
    UnknownMessage {
        /// Message id in the header.
        msg_id: u32,
    },
    /// A MAVLink 2 header with incompatibility flags other than "signed" (the spec says drop it).
    UnsupportedFlags {
        /// The incompatibility flags byte.
        flags: u8,
    },
    /// CRC correct but the payload does not parse (an enum value out of range, an oversized payload).
    InvalidPayload {
        /// Message id of the frame.
        msg_id: u32,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadCrc { msg_id } => write!(f, "bad CRC on a frame of message {msg_id}"),
            Self::UnknownMessage { msg_id } => write!(f, "unknown message id {msg_id}"),
            Self::UnsupportedFlags { flags } => {
                write!(f, "unsupported MAVLink 2 incompatibility flags {flags:#04x}")
            }
            Self::InvalidPayload { msg_id } => {
                write!(f, "payload of message {msg_id} does not parse")
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// Counters since the decoder was created (wrapping).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Frames decoded into messages.
    pub frames: u32,
    /// Candidate frames of known messages whose CRC failed.
    pub bad_crc: u32,
    /// Candidate frames naming an unknown message id.
    pub unknown_message: u32,
    /// MAVLink 2 candidates with unsupported incompatibility flags.
    pub unsupported_flags: u32,
    /// Frames with a good CRC whose payload did not parse.
    pub invalid_payload: u32,
    /// Bytes skipped while looking for a start-of-frame marker.
    pub skipped_bytes: u32,
}

/// Incremental decoder for dialect `M` (default: this crate's [`MavMessage`]).
///
/// Invariant: between calls the buffer holds at most a strict prefix of one candidate frame,
/// so one more byte always fits. A rejected candidate is dropped one byte at a time (rescan from
/// the byte after its STX), so garbage in front of a real frame never hides that frame.
#[derive(Debug, Clone)]
pub struct Decoder<M = MavMessage> {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    stats: DecoderStats,
    dialect: PhantomData<fn() -> M>,
}

impl<M: Message> Default for Decoder<M> {
    fn default() -> Self {
        Self::for_dialect()
    }
}

impl Decoder<MavMessage> {
    /// An empty decoder for this crate's dialect.
    pub const fn new() -> Self {
        Self::for_dialect()
    }
}

/// What the buffer holds right now.
enum Scan {
    NeedMore,
    Rejected(DecodeError),
    Frame(FrameInfo),
}

/// A CRC-checked frame at the start of the buffer, not parsed yet.
struct FrameInfo {
    header: MavHeader,
    version: MavlinkVersion,
    signed: bool,
    msg_id: u32,
    payload_start: usize,
    payload_len: usize,
    frame_len: usize,
}

impl<M: Message> Decoder<M> {
    /// An empty decoder for dialect `M` (another generated `MavMessage`).
    pub const fn for_dialect() -> Self {
        Self {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            stats: DecoderStats {
                frames: 0,
                bad_crc: 0,
                unknown_message: 0,
                unsupported_flags: 0,
                invalid_payload: 0,
                skipped_bytes: 0,
            },
            dialect: PhantomData,
        }
    }

    /// Counters so far.
    pub const fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes buffered as the prefix of a frame not complete yet.
    pub const fn buffered_len(&self) -> usize {
        self.len
    }

    /// Forgets buffered bytes (counters are kept).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Feeds `input`; the iterator yields every event those bytes complete. Bytes are consumed
    /// only as the iterator is advanced: drive it to the end (a `for` loop does).
    pub fn feed<'a>(&'a mut self, input: &'a [u8]) -> Feed<'a, M> {
        Feed { decoder: self, input, byte: None, flush: false }
    }

    /// Feeds one byte (e.g. from a UART interrupt); one byte can complete several events.
    pub fn push(&mut self, byte: u8) -> Feed<'_, M> {
        Feed { decoder: self, input: &[], byte: Some(byte), flush: false }
    }

    /// End of input (or the line went idle): a pending candidate cannot complete, so it is given
    /// up byte by byte and the rest of the buffer rescanned. A fake STX near the end of a stream
    /// would otherwise hold the real frames behind it until enough bytes arrive. The iterator
    /// yields the events found; once it is exhausted the buffer is empty.
    pub fn flush(&mut self) -> Feed<'_, M> {
        Feed { decoder: self, input: &[], byte: None, flush: true }
    }

    /// Next event from the buffered bytes, or None when more bytes are needed.
    fn poll(&mut self) -> Option<Result<DecodedFrame<M>, DecodeError>> {
        let info = match self.scan() {
            Scan::NeedMore => return None,
            Scan::Rejected(error) => return Some(Err(error)),
            Scan::Frame(info) => info,
        };
        let payload = &self.buf[info.payload_start..info.payload_start + info.payload_len];
        let parsed = M::parse(info.version, info.msg_id, payload);
        self.consume(info.frame_len);
        Some(match parsed {
            Ok(message) => {
                self.stats.frames = self.stats.frames.wrapping_add(1);
                Ok(DecodedFrame {
                    header: info.header,
                    version: info.version,
                    signed: info.signed,
                    message,
                })
            }
            Err(_) => {
                self.stats.invalid_payload = self.stats.invalid_payload.wrapping_add(1);
                Err(DecodeError::InvalidPayload { msg_id: info.msg_id })
            }
        })
    }

    /// Finds the next complete, CRC-checked frame in the buffer, or the next rejected candidate.
    fn scan(&mut self) -> Scan {
        // Drop everything before the first start-of-frame marker.
        let stx_at = self.buf[..self.len]
            .iter()
            .position(|&b| b == STX_V2 || b == STX_V1)
            .unwrap_or(self.len);
        if stx_at > 0 {
            self.stats.skipped_bytes = self.stats.skipped_bytes.wrapping_add(stx_at as u32);
            self.consume(stx_at);
        }
        if self.len < 2 {
            return Scan::NeedMore;
        }
        let v2 = self.buf[0] == STX_V2;
        let header_len = if v2 { HEADER_LEN_V2 } else { HEADER_LEN_V1 };
        if self.len < header_len {
            return Scan::NeedMore;
        }
        let payload_len = usize::from(self.buf[1]);
        let flags = if v2 { self.buf[2] } else { 0 };
        if flags & !IFLAG_SIGNED != 0 {
            self.stats.unsupported_flags = self.stats.unsupported_flags.wrapping_add(1);
            self.consume(1);
            return Scan::Rejected(DecodeError::UnsupportedFlags { flags });
        }
        let msg_id = if v2 {
            u32::from_le_bytes([self.buf[7], self.buf[8], self.buf[9], 0])
        } else {
            u32::from(self.buf[5])
        };
        let crc_extra = M::extra_crc(msg_id);
        // extra_crc() is 0 for unknown ids; a known message may also have 0, so confirm.
        if crc_extra == 0 && M::default_message_from_id(msg_id).is_none() {
            self.stats.unknown_message = self.stats.unknown_message.wrapping_add(1);
            self.consume(1);
            return Scan::Rejected(DecodeError::UnknownMessage { msg_id });
        }
        let signed = flags & IFLAG_SIGNED != 0;
        let crc_at = header_len + payload_len;
        let frame_len = crc_at + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 };
        if self.len < frame_len {
            return Scan::NeedMore;
        }
        let wire_crc = u16::from_le_bytes([self.buf[crc_at], self.buf[crc_at + 1]]);
        if frame_crc(&self.buf[1..crc_at], crc_extra) != wire_crc {
            self.stats.bad_crc = self.stats.bad_crc.wrapping_add(1);
            self.consume(1);
            return Scan::Rejected(DecodeError::BadCrc { msg_id });
        }
        let (sequence, system_id, component_id) = if v2 {
            (self.buf[4], self.buf[5], self.buf[6])
        } else {
            (self.buf[2], self.buf[3], self.buf[4])
        };
        Scan::Frame(FrameInfo {
            header: MavHeader { system_id: u32::from(system_id), component_id, sequence },
            version: if v2 { MavlinkVersion::V2 } else { MavlinkVersion::V1 },
            signed,
            msg_id,
            payload_start: header_len,
            payload_len,
            frame_len,
        })
    }

    /// Removes the first `n` buffered bytes.
    fn consume(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// Appends one byte; the buffer invariant guarantees room.
    fn append(&mut self, byte: u8) {
        if self.len == MAX_FRAME_LEN {
            // Unreachable by the invariant (no candidate is longer than the buffer); dropping the
            // oldest byte keeps the decoder total rather than panicking.
            self.consume(1);
        }
        self.buf[self.len] = byte;
        self.len += 1;
    }
}

/// Iterator over the events a chunk of input completes; see [`Decoder::feed`].
#[derive(Debug)]
pub struct Feed<'a, M: Message> {
    decoder: &'a mut Decoder<M>,
    input: &'a [u8],
    byte: Option<u8>,
    flush: bool,
}

impl<M: Message> Iterator for Feed<'_, M> {
    type Item = Result<DecodedFrame<M>, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(event) = self.decoder.poll() {
                return Some(event);
            }
            if let Some(byte) = self.byte.take() {
                self.decoder.append(byte);
                continue;
            }
            if let Some((&byte, rest)) = self.input.split_first() {
                self.input = rest;
                self.decoder.append(byte);
            } else if self.flush && self.decoder.len > 0 {
                self.decoder.stats.skipped_bytes = self.decoder.stats.skipped_bytes.wrapping_add(1);
                self.decoder.consume(1);
            } else {
                return None;
            }
        }
    }
}
