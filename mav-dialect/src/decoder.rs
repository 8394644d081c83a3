//! Byte-fed incremental MAVLink v1/v2 decoder over the linear [`Scanner`]: no heap, no I/O traits.
//! Push bytes as they arrive (UART ISR, socket read); get typed messages or typed errors out.
//! Not a router: it decodes into a dialect's `MavMessage`, it does not forward raw frames.

use core::fmt;
use core::marker::PhantomData;

use mavlink_core::{MavHeader, MavlinkVersion, Message};

use crate::frame_view::{DialectCrcExtras, DialectLengths};
use crate::scanner::{Rejection, ScanPolicy, Scanned, Scanner};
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
    /// Candidate frames of known messages whose CRC failed (or whose length is impossible for
    /// the message: reported as [`DecodeError::BadCrc`] too).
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

/// Incremental decoder for dialect `M` (default: this crate's [`MavMessage`]), over the crate's
/// linear [`Scanner`] (no false-start preemption, unknown ids rejected).
///
/// Invariant: between calls the scanner holds at most a strict prefix of one candidate frame. A
/// rejected candidate is dropped one byte at a time (rescan from the byte after its STX), so
/// garbage in front of a real frame never hides that frame.
#[derive(Debug, Clone)]
pub struct Decoder<M = MavMessage> {
    scanner: Scanner,
    frames: u32,
    invalid_payload: u32,
    dialect: PhantomData<fn() -> M>,
}

impl<M: Message + DialectLengths> Default for Decoder<M> {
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

impl<M: Message + DialectLengths> Decoder<M> {
    /// An empty decoder for dialect `M` (another generated `MavMessage`).
    pub const fn for_dialect() -> Self {
        Self {
            scanner: Scanner::new(ScanPolicy::DECODER),
            frames: 0,
            invalid_payload: 0,
            dialect: PhantomData,
        }
    }

    /// Counters so far (wrapping at `u32`).
    pub const fn stats(&self) -> DecoderStats {
        let scan = self.scanner.stats();
        DecoderStats {
            frames: self.frames,
            bad_crc: scan.bad_crc.wrapping_add(scan.bad_length) as u32,
            unknown_message: scan.unknown_message as u32,
            unsupported_flags: scan.unsupported_flags as u32,
            invalid_payload: self.invalid_payload,
            skipped_bytes: scan.skipped_bytes.wrapping_add(scan.incomplete) as u32,
        }
    }

    /// Work done by the scanner so far (see [`Scanner::steps`]).
    pub const fn scanner_steps(&self) -> u64 {
        self.scanner.steps()
    }

    /// Bytes buffered as the prefix of a frame not complete yet.
    pub const fn buffered_len(&self) -> usize {
        self.scanner.pending()
    }

    /// Forgets buffered bytes (counted as skipped).
    pub fn clear(&mut self) {
        self.scanner.clear();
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
    fn poll(&mut self, end_of_input: bool) -> Option<Result<DecodedFrame<M>, DecodeError>> {
        let extras = DialectCrcExtras::<M>::new();
        loop {
            let frame = match self.scanner.next(&extras, end_of_input)? {
                Scanned::Frame { frame, .. } => frame,
                Scanned::Rejected(rejection) => match rejection {
                    Rejection::BadCrc { msg_id } => {
                        return Some(Err(DecodeError::BadCrc { msg_id }))
                    }
                    // A length the message cannot have: as corrupt as a bad checksum.
                    Rejection::BadLength { msg_id, .. } => {
                        return Some(Err(DecodeError::BadCrc { msg_id }))
                    }
                    Rejection::UnknownMessage { msg_id } => {
                        return Some(Err(DecodeError::UnknownMessage { msg_id }))
                    }
                    Rejection::UnsupportedFlags { flags } => {
                        return Some(Err(DecodeError::UnsupportedFlags { flags }))
                    }
                    // Given up at the end of input (counted as skipped), or not produced by the
                    // decoder's policy: nothing to report.
                    Rejection::Incomplete
                    | Rejection::FalseStart
                    | Rejection::UnframedUnknown { .. } => continue,
                },
            };
            let header = frame.header();
            let msg_id = header.msg_id;
            let parsed = M::parse(header.version, msg_id, frame.payload());
            return Some(match parsed {
                Ok(message) => {
                    self.frames = self.frames.wrapping_add(1);
                    Ok(DecodedFrame {
                        header: MavHeader {
                            system_id: u32::from(header.sysid),
                            component_id: header.compid,
                            sequence: header.seq,
                        },
                        version: header.version,
                        signed: header.is_signed(),
                        message,
                    })
                }
                Err(_) => {
                    self.invalid_payload = self.invalid_payload.wrapping_add(1);
                    Err(DecodeError::InvalidPayload { msg_id })
                }
            });
        }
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

impl<M: Message + DialectLengths> Iterator for Feed<'_, M> {
    type Item = Result<DecodedFrame<M>, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let end_of_input = self.flush && self.byte.is_none() && self.input.is_empty();
            if let Some(event) = self.decoder.poll(end_of_input) {
                return Some(event);
            }
            if let Some(byte) = self.byte.take() {
                self.decoder.scanner.push(&[byte]);
            } else if !self.input.is_empty() {
                let taken = self.decoder.scanner.push(self.input);
                self.input = &self.input[taken..];
            } else {
                return None;
            }
        }
    }
}
