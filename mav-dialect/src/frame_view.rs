//! A typed view over the bytes of one MAVLink 1/2 frame, smoltcp `Packet<T>` style: header fields,
//! payload, checksum and signature block read in place. If [`Frame::new_checked`] (or
//! [`Frame::check_len`]) returned `Ok`, no accessor panics. Decoding payloads is not done here.

use core::fmt;
use core::marker::PhantomData;

use mavlink_core::{MavlinkVersion, Message};

use crate::frame::{
    frame_crc, CRC_LEN, HEADER_LEN_V1, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V1, STX_V2,
};

/// Byte offsets shared by both versions.
mod field {
    /// Magic (start-of-frame) byte.
    pub const MAGIC: usize = 0;
    /// Payload length byte.
    pub const LEN: usize = 1;
    /// MAVLink 2 only: incompatibility flags, compatibility flags.
    pub const V2_INCOMPAT: usize = 2;
    pub const V2_COMPAT: usize = 3;
    /// Sequence, system id, component id, message id (low byte first) per version.
    pub const V1_SEQ: usize = 2;
    pub const V2_SEQ: usize = 4;
    /// Message id: one byte in MAVLink 1, three (little endian) in MAVLink 2.
    pub const V1_MSGID: usize = 5;
    pub const V2_MSGID: usize = 7;
    /// Link id and 48-bit timestamp lead the signature block; the 6-byte signature ends it.
    pub const SIG_LINK_ID: usize = 0;
    pub const SIG_TIMESTAMP: usize = 1;
    pub const SIG_TIMESTAMP_LEN: usize = 6;
    pub const SIG_VALUE: usize = 7;
}

/// Whether `byte` is a start-of-frame marker of either version.
#[inline]
pub const fn is_magic(byte: u8) -> bool {
    byte == STX_V1 || byte == STX_V2
}

/// Where the CRC_EXTRA byte of a message id comes from (a generated dialect, a router's table),
/// and what payload length its frames may announce.
pub trait CrcExtras {
    /// The CRC_EXTRA of `msg_id`, or `None` when the dialect does not define that message.
    fn crc_extra(&self, msg_id: u32) -> Option<u8>;

    /// The payload length of every MAVLink 1 frame of the known message `msg_id`: its base fields
    /// (MAVLink 1 carries no extension fields; mavlink C, rust-mavlink and pymavlink all send
    /// exactly these bytes). `None` = not known, any length is checksummed.
    fn v1_payload_len(&self, msg_id: u32) -> Option<u8> {
        let _ = msg_id;
        None
    }

    /// The largest payload a MAVLink 2 frame of the known message `msg_id` may announce: its base
    /// plus extension fields (MAVLink 2 only trims trailing zeros, never adds). `None` = not
    /// known, any length is checksummed.
    fn max_payload_len(&self, msg_id: u32) -> Option<u8> {
        let _ = msg_id;
        None
    }
}

/// Per-id payload lengths of a generated dialect (src/lengths.rs implements it for
/// [`crate::MavMessage`] from tables build.rs generates): a match, no message is built.
pub trait DialectLengths {
    /// See [`CrcExtras::v1_payload_len`].
    fn v1_payload_len(msg_id: u32) -> Option<u8>;
    /// See [`CrcExtras::max_payload_len`].
    fn max_payload_len(msg_id: u32) -> Option<u8>;
}

/// Whether the payload length in `header` is one a frame of its (known) message may carry (MAVLink
/// 1: exactly the base fields; MAVLink 2: at most base plus extensions): checked before any
/// checksum, so a candidate with an impossible length costs no CRC.
#[inline]
pub fn payload_len_possible<E: CrcExtras + ?Sized>(extras: &E, header: &Header) -> bool {
    match header.version {
        MavlinkVersion::V1 => {
            extras.v1_payload_len(header.msg_id).is_none_or(|len| len == header.payload_len)
        }
        MavlinkVersion::V2 => {
            extras.max_payload_len(header.msg_id).is_none_or(|max| header.payload_len <= max)
        }
    }
}

/// [`CrcExtras`] of a generated dialect `M` (rust-mavlink's `Message::extra_crc`).
pub struct DialectCrcExtras<M>(PhantomData<fn() -> M>);

impl<M> DialectCrcExtras<M> {
    /// The lookup for dialect `M`.
    pub const fn new() -> Self {
        Self(PhantomData)
    }
}

impl<M> Default for DialectCrcExtras<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M> fmt::Debug for DialectCrcExtras<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("DialectCrcExtras")
    }
}

impl<M: Message + DialectLengths> CrcExtras for DialectCrcExtras<M> {
    #[inline]
    fn crc_extra(&self, msg_id: u32) -> Option<u8> {
        let extra = M::extra_crc(msg_id);
        // extra_crc() is 0 for unknown ids; a known message may also have 0, so confirm.
        if extra == 0 && M::default_message_from_id(msg_id).is_none() {
            None
        } else {
            Some(extra)
        }
    }

    #[inline]
    fn v1_payload_len(&self, msg_id: u32) -> Option<u8> {
        M::v1_payload_len(msg_id)
    }

    #[inline]
    fn max_payload_len(&self, msg_id: u32) -> Option<u8> {
        M::max_payload_len(msg_id)
    }
}

/// Why bytes are not (yet) a MAVLink frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The first byte is neither 0xFE nor 0xFD.
    BadMagic(u8),
    /// Fewer bytes than the header (or the frame it announces) needs.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// More bytes than the header announces (only from exact-length checks).
    TrailingBytes {
        /// Bytes the header announces.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// A MAVLink 2 incompat flag other than "signed" (the spec says: drop the frame).
    UnsupportedFlags(u8),
    /// The message id is not in the dialect, so the checksum cannot be verified.
    UnknownMessage {
        /// Message id in the header.
        msg_id: u32,
    },
    /// The checksum does not match.
    BadCrc {
        /// Message id in the header.
        msg_id: u32,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic(byte) => write!(f, "not a MAVLink frame: first byte {byte:#04x}"),
            Self::Truncated { needed, got } => {
                write!(f, "truncated frame: need {needed} bytes, got {got}")
            }
            Self::TrailingBytes { expected, got } => {
                write!(f, "frame is {got} bytes but its header announces {expected}")
            }
            Self::UnsupportedFlags(flags) => {
                write!(f, "unsupported MAVLink 2 incompat flags {flags:#04x}")
            }
            Self::UnknownMessage { msg_id } => write!(f, "unknown message id {msg_id}"),
            Self::BadCrc { msg_id } => write!(f, "bad checksum for message id {msg_id}"),
        }
    }
}

impl core::error::Error for FrameError {}

/// The header fields of a MAVLink 1 or 2 frame, copied out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Told by the magic byte.
    pub version: MavlinkVersion,
    /// Payload bytes on the wire (MAVLink 2 trims trailing zeros).
    pub payload_len: u8,
    /// Always 0 for MAVLink 1.
    pub incompat_flags: u8,
    /// Always 0 for MAVLink 1.
    pub compat_flags: u8,
    /// Sequence number.
    pub seq: u8,
    /// Sender system id.
    pub sysid: u8,
    /// Sender component id.
    pub compid: u8,
    /// Message id (24 bits in MAVLink 2).
    pub msg_id: u32,
}

impl Header {
    /// Reads the header at the start of `bytes` (which may hold more than one frame).
    pub fn parse(bytes: &[u8]) -> Result<Self, FrameError> {
        let Some(&magic) = bytes.first() else {
            return Err(FrameError::Truncated { needed: 1, got: 0 });
        };
        let header_len = match magic {
            STX_V1 => HEADER_LEN_V1,
            STX_V2 => HEADER_LEN_V2,
            other => return Err(FrameError::BadMagic(other)),
        };
        let Some(h) = bytes.get(..header_len) else {
            return Err(FrameError::Truncated { needed: header_len, got: bytes.len() });
        };
        if magic == STX_V1 {
            return Ok(Header {
                version: MavlinkVersion::V1,
                payload_len: h[field::LEN],
                incompat_flags: 0,
                compat_flags: 0,
                seq: h[field::V1_SEQ],
                sysid: h[field::V1_SEQ + 1],
                compid: h[field::V1_SEQ + 2],
                msg_id: u32::from(h[field::V1_MSGID]),
            });
        }
        let incompat = h[field::V2_INCOMPAT];
        if incompat & !IFLAG_SIGNED != 0 {
            return Err(FrameError::UnsupportedFlags(incompat));
        }
        let id = field::V2_MSGID;
        Ok(Header {
            version: MavlinkVersion::V2,
            payload_len: h[field::LEN],
            incompat_flags: incompat,
            compat_flags: h[field::V2_COMPAT],
            seq: h[field::V2_SEQ],
            sysid: h[field::V2_SEQ + 1],
            compid: h[field::V2_SEQ + 2],
            msg_id: u32::from_le_bytes([h[id], h[id + 1], h[id + 2], 0]),
        })
    }

    /// Header length in bytes, magic included.
    pub const fn header_len(&self) -> usize {
        match self.version {
            MavlinkVersion::V1 => HEADER_LEN_V1,
            MavlinkVersion::V2 => HEADER_LEN_V2,
        }
    }

    /// Whether a MAVLink 2 signature block follows the checksum.
    pub const fn is_signed(&self) -> bool {
        self.incompat_flags & IFLAG_SIGNED != 0
    }

    /// Total frame length: header, payload, checksum and, if signed, the signature block.
    pub const fn frame_len(&self) -> usize {
        let signature = if self.is_signed() { SIGNATURE_LEN } else { 0 };
        self.header_len() + self.payload_len as usize + CRC_LEN + signature
    }
}

/// Whether the checksum of the whole frame `frame` (described by `header`) matches `crc_extra`.
/// False (never a panic) when `frame` is shorter than the header says.
#[inline]
pub fn crc_matches(header: &Header, frame: &[u8], crc_extra: u8) -> bool {
    let crc_at = header.header_len() + usize::from(header.payload_len);
    match (frame.get(1..crc_at), frame.get(crc_at..crc_at + CRC_LEN)) {
        (Some(covered), Some(crc)) => {
            frame_crc(covered, crc_extra) == u16::from_le_bytes([crc[0], crc[1]])
        }
        _ => false,
    }
}

/// A read/write view over one frame at the start of `buffer` (the buffer may be longer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Frame<T> {
    /// Wraps `buffer` without any check: accessors may panic until [`Frame::check_len`] passes.
    pub const fn new_unchecked(buffer: T) -> Self {
        Frame { buffer }
    }

    /// Wraps `buffer` after checking magic, flags, length and, through `extras`, the checksum.
    /// A message id `extras` does not know is [`FrameError::UnknownMessage`]; use
    /// [`Frame::new_len_checked`] to take such frames unverified.
    pub fn new_checked<E: CrcExtras + ?Sized>(buffer: T, extras: &E) -> Result<Self, FrameError> {
        let frame = Self::new_len_checked(buffer)?;
        let header = frame.header();
        let crc_extra = extras
            .crc_extra(header.msg_id)
            .ok_or(FrameError::UnknownMessage { msg_id: header.msg_id })?;
        frame.check_crc(crc_extra)?;
        Ok(frame)
    }

    /// Wraps `buffer` after checking magic, flags and length only (the checksum is not verified).
    pub fn new_len_checked(buffer: T) -> Result<Self, FrameError> {
        let frame = Self::new_unchecked(buffer);
        frame.check_len()?;
        Ok(frame)
    }

    /// Checks that the buffer holds a whole frame with a known magic byte and supported flags.
    /// Once this returns `Ok`, no accessor panics.
    pub fn check_len(&self) -> Result<(), FrameError> {
        let header = Header::parse(self.buffer.as_ref())?;
        let needed = header.frame_len();
        let got = self.buffer.as_ref().len();
        if got < needed {
            return Err(FrameError::Truncated { needed, got });
        }
        Ok(())
    }

    /// Checks the checksum against the message's CRC_EXTRA.
    pub fn check_crc(&self, crc_extra: u8) -> Result<(), FrameError> {
        let header = self.header();
        if crc_matches(&header, self.buffer.as_ref(), crc_extra) {
            Ok(())
        } else {
            Err(FrameError::BadCrc { msg_id: header.msg_id })
        }
    }

    /// The wrapped buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    fn bytes(&self) -> &[u8] {
        self.buffer.as_ref()
    }

    /// The header fields.
    pub fn header(&self) -> Header {
        // Callers went through check_len (or know the bytes); the fallback keeps this total.
        Header::parse(self.bytes()).unwrap_or(Header {
            version: MavlinkVersion::V2,
            payload_len: 0,
            incompat_flags: 0,
            compat_flags: 0,
            seq: 0,
            sysid: 0,
            compid: 0,
            msg_id: 0,
        })
    }

    /// Protocol version, told by the magic byte.
    pub fn version(&self) -> MavlinkVersion {
        if self.bytes()[field::MAGIC] == STX_V1 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        }
    }

    fn is_v1(&self) -> bool {
        self.bytes()[field::MAGIC] == STX_V1
    }

    /// Header length including the magic byte.
    pub fn header_len(&self) -> usize {
        if self.is_v1() {
            HEADER_LEN_V1
        } else {
            HEADER_LEN_V2
        }
    }

    /// Payload length field.
    pub fn payload_len(&self) -> u8 {
        self.bytes()[field::LEN]
    }

    /// Incompatibility flags (0 for MAVLink 1).
    pub fn incompat_flags(&self) -> u8 {
        if self.is_v1() {
            0
        } else {
            self.bytes()[field::V2_INCOMPAT]
        }
    }

    /// Compatibility flags (0 for MAVLink 1).
    pub fn compat_flags(&self) -> u8 {
        if self.is_v1() {
            0
        } else {
            self.bytes()[field::V2_COMPAT]
        }
    }

    fn seq_at(&self) -> usize {
        if self.is_v1() {
            field::V1_SEQ
        } else {
            field::V2_SEQ
        }
    }

    /// Sequence number.
    pub fn seq(&self) -> u8 {
        self.bytes()[self.seq_at()]
    }

    /// Sender system id.
    pub fn sysid(&self) -> u8 {
        self.bytes()[self.seq_at() + 1]
    }

    /// Sender component id.
    pub fn compid(&self) -> u8 {
        self.bytes()[self.seq_at() + 2]
    }

    /// Message id.
    pub fn msg_id(&self) -> u32 {
        let b = self.bytes();
        if self.is_v1() {
            u32::from(b[field::V1_MSGID])
        } else {
            let id = field::V2_MSGID;
            u32::from_le_bytes([b[id], b[id + 1], b[id + 2], 0])
        }
    }

    /// Whether a signature block follows the checksum.
    pub fn is_signed(&self) -> bool {
        self.incompat_flags() & IFLAG_SIGNED != 0
    }

    fn crc_at(&self) -> usize {
        self.header_len() + usize::from(self.payload_len())
    }

    /// Whole frame length (header, payload, checksum, signature block if signed).
    pub fn frame_len(&self) -> usize {
        self.crc_at() + CRC_LEN + if self.is_signed() { SIGNATURE_LEN } else { 0 }
    }

    /// The frame's bytes exactly (the buffer may hold more after them).
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes()[..self.frame_len()]
    }

    /// The payload as sent.
    pub fn payload(&self) -> &[u8] {
        &self.bytes()[self.header_len()..self.crc_at()]
    }

    /// The checksum as carried on the wire.
    pub fn checksum(&self) -> u16 {
        let at = self.crc_at();
        u16::from_le_bytes([self.bytes()[at], self.bytes()[at + 1]])
    }

    /// The bytes a MAVLink 2 signature is computed over before the key-independent part: header,
    /// payload and checksum (the signature block's link id and timestamp follow them).
    pub fn signed_part(&self) -> &[u8] {
        &self.bytes()[..self.crc_at() + CRC_LEN]
    }

    /// The 13-byte signature block (link id, 48-bit timestamp, 6-byte signature), if signed.
    pub fn signature_block(&self) -> Option<&[u8]> {
        if !self.is_signed() {
            return None;
        }
        let at = self.crc_at() + CRC_LEN;
        Some(&self.bytes()[at..at + SIGNATURE_LEN])
    }

    /// Link id of the signature block, if signed.
    pub fn signature_link_id(&self) -> Option<u8> {
        self.signature_block().map(|s| s[field::SIG_LINK_ID])
    }

    /// Timestamp of the signature block (10 µs units since 2015-01-01), if signed.
    pub fn signature_timestamp(&self) -> Option<u64> {
        self.signature_block().map(|s| {
            let mut le = [0u8; 8];
            le[..field::SIG_TIMESTAMP_LEN].copy_from_slice(
                &s[field::SIG_TIMESTAMP..field::SIG_TIMESTAMP + field::SIG_TIMESTAMP_LEN],
            );
            u64::from_le_bytes(le)
        })
    }

    /// The 6-byte signature value, if signed.
    pub fn signature(&self) -> Option<&[u8]> {
        self.signature_block().map(|s| &s[field::SIG_VALUE..])
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Frame<T> {
    fn bytes_mut(&mut self) -> &mut [u8] {
        self.buffer.as_mut()
    }

    /// Sets the sequence number (the checksum must be refilled afterwards).
    pub fn set_seq(&mut self, seq: u8) {
        let at = self.seq_at();
        self.bytes_mut()[at] = seq;
    }

    /// Sets the sender system id (the checksum must be refilled afterwards).
    pub fn set_sysid(&mut self, sysid: u8) {
        let at = self.seq_at() + 1;
        self.bytes_mut()[at] = sysid;
    }

    /// Sets the sender component id (the checksum must be refilled afterwards).
    pub fn set_compid(&mut self, compid: u8) {
        let at = self.seq_at() + 2;
        self.bytes_mut()[at] = compid;
    }

    /// The payload, writable (the checksum must be refilled afterwards).
    pub fn payload_mut(&mut self) -> &mut [u8] {
        let (from, to) = (self.header_len(), self.crc_at());
        &mut self.bytes_mut()[from..to]
    }

    /// Recomputes and writes the checksum for `crc_extra`.
    pub fn fill_checksum(&mut self, crc_extra: u8) {
        let at = self.crc_at();
        let crc = frame_crc(&self.bytes()[1..at], crc_extra);
        self.bytes_mut()[at..at + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MavMessage;

    /// HEARTBEAT v1 from 1/1 (pymavlink): custom_mode 4, type 2, autopilot 3, crc E4 E1.
    const HEARTBEAT_V1: [u8; 17] = [
        0xFE, 0x09, 0x00, 0x01, 0x01, 0x00, 0x04, 0x00, 0x00, 0x00, 0x02, 0x03, 0x51, 0x03, 0x03,
        0xE4, 0xE1,
    ];
    /// DISTANCE_SENSOR v2 from 1/158, signed: link id 0, timestamp 1, signature 4B 53 E2 DE 27 14.
    const DISTANCE_SENSOR_SIGNED: [u8; 39] = [
        0xFD, 0x0E, 0x01, 0x00, 0x00, 0x01, 0x9E, 0x84, 0x00, 0x00, 0xE8, 0x03, 0x00, 0x00, 0x14,
        0x00, 0x90, 0x01, 0x7B, 0x00, 0x01, 0x07, 0x00, 0xFF, 0x45, 0x4B, 0x00, 0x01, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x4B, 0x53, 0xE2, 0xDE, 0x27, 0x14,
    ];

    const EXTRAS: DialectCrcExtras<MavMessage> = DialectCrcExtras::new();

    #[test]
    fn accessors_of_a_v1_frame() {
        let frame = Frame::new_checked(&HEARTBEAT_V1[..], &EXTRAS).expect("valid");
        assert_eq!(frame.version(), MavlinkVersion::V1);
        assert_eq!((frame.payload_len(), frame.seq(), frame.sysid(), frame.compid()), (9, 0, 1, 1));
        assert_eq!((frame.msg_id(), frame.incompat_flags(), frame.compat_flags()), (0, 0, 0));
        assert_eq!(frame.payload(), &HEARTBEAT_V1[6..15]);
        assert_eq!(frame.checksum(), 0xE1E4);
        assert_eq!(frame.frame_len(), 17);
        assert_eq!(frame.signature_block(), None);
    }

    #[test]
    fn accessors_of_a_signed_v2_frame() {
        let frame = Frame::new_checked(&DISTANCE_SENSOR_SIGNED[..], &EXTRAS).expect("valid");
        assert_eq!(frame.version(), MavlinkVersion::V2);
        assert_eq!((frame.sysid(), frame.compid(), frame.msg_id()), (1, 158, 132));
        assert!(frame.is_signed());
        assert_eq!(frame.signature_link_id(), Some(0));
        assert_eq!(frame.signature_timestamp(), Some(1));
        assert_eq!(frame.signature(), Some(&[0x4B, 0x53, 0xE2, 0xDE, 0x27, 0x14][..]));
        assert_eq!(frame.signed_part().len(), 26);
        assert_eq!(frame.header().frame_len(), 39);
    }

    #[test]
    fn checks_reject_with_the_reason() {
        let mut bad = HEARTBEAT_V1;
        bad[8] ^= 1;
        assert_eq!(Frame::new_checked(&bad[..], &EXTRAS), Err(FrameError::BadCrc { msg_id: 0 }));
        assert_eq!(
            Frame::new_checked(&HEARTBEAT_V1[..16], &EXTRAS),
            Err(FrameError::Truncated { needed: 17, got: 16 })
        );
        assert_eq!(Frame::new_checked(&[0x55u8][..], &EXTRAS), Err(FrameError::BadMagic(0x55)));
        let mut unknown = HEARTBEAT_V1;
        unknown[5] = 0xC8; // 200: not in common.xml
        assert_eq!(
            Frame::new_checked(&unknown[..], &EXTRAS),
            Err(FrameError::UnknownMessage { msg_id: 200 })
        );
        assert!(Frame::new_len_checked(&unknown[..]).is_ok());
        // Every prefix of every length either fails the length check or is whole: never a panic.
        for len in 0..DISTANCE_SENSOR_SIGNED.len() {
            let prefix = &DISTANCE_SENSOR_SIGNED[..len];
            assert!(Frame::new_checked(prefix, &EXTRAS).is_err(), "prefix {len}");
        }
    }

    #[test]
    fn setters_and_fill_checksum_make_a_valid_frame() {
        let mut bytes = HEARTBEAT_V1;
        let mut frame = Frame::new_unchecked(&mut bytes[..]);
        frame.set_sysid(7);
        frame.set_compid(158);
        frame.set_seq(9);
        frame.payload_mut()[0] = 5;
        frame.fill_checksum(50);
        let frame = Frame::new_checked(&bytes[..], &EXTRAS).expect("refilled");
        assert_eq!(
            (frame.sysid(), frame.compid(), frame.seq(), frame.payload()[0]),
            (7, 158, 9, 5)
        );
    }
}
