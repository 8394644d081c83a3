//! Typed views over the bytes of one MAVLink frame: the header fields, and a whole frame whose length
//! and checksum were verified. If `Frame::parse` returned `Ok`, no accessor panics.

use super::{
    frame_crc, MessageInfo, MessageTable, CHECKSUM_LEN, INCOMPAT_FLAG_SIGNED, MAGIC_V1, MAGIC_V2,
    SIGNATURE_LEN, V1_HEADER_LEN, V2_HEADER_LEN,
};

/// MAVLink protocol version of a frame, told by its magic byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MavVersion {
    /// 0xFE frames: 8-bit message id, no flags, no signing.
    V1,
    /// 0xFD frames: 24-bit message id, incompat/compat flags, optional signature.
    V2,
}

/// Why bytes are not a MAVLink frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The first byte is neither 0xFE nor 0xFD.
    #[error("not a MAVLink frame: first byte {0:#04x}")]
    BadMagic(u8),
    /// Fewer bytes than the header (or the frame it announces) needs.
    #[error("truncated frame: need {needed} bytes, got {got}")]
    Truncated { needed: usize, got: usize },
    /// More bytes than the header announces.
    #[error("frame is {got} bytes but its header announces {expected}")]
    TrailingBytes { expected: usize, got: usize },
    /// A MAVLink 2 incompat flag this implementation does not know (the spec says: drop the frame).
    #[error("unsupported MAVLink 2 incompat flags {0:#04x}")]
    UnsupportedFlags(u8),
    /// The checksum does not match (message id known, so crc_extra is known).
    #[error("bad checksum for message id {msg_id}")]
    BadCrc { msg_id: u32 },
}

/// The header fields of a MAVLink 1 or 2 frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    pub version: MavVersion,
    pub payload_len: u8,
    /// Always 0 for MAVLink 1.
    pub incompat_flags: u8,
    /// Always 0 for MAVLink 1.
    pub compat_flags: u8,
    pub seq: u8,
    pub sysid: u8,
    pub compid: u8,
    pub msg_id: u32,
}

impl FrameHeader {
    /// Reads the header at the start of `bytes` (which may hold more than one frame).
    pub fn parse(bytes: &[u8]) -> Result<Self, FrameError> {
        let Some(&magic) = bytes.first() else {
            return Err(FrameError::Truncated { needed: 1, got: 0 });
        };
        let header_len = match magic {
            MAGIC_V1 => V1_HEADER_LEN,
            MAGIC_V2 => V2_HEADER_LEN,
            other => return Err(FrameError::BadMagic(other)),
        };
        let Some(h) = bytes.get(..header_len) else {
            return Err(FrameError::Truncated { needed: header_len, got: bytes.len() });
        };
        let header = if magic == MAGIC_V1 {
            FrameHeader {
                version: MavVersion::V1,
                payload_len: h[1],
                incompat_flags: 0,
                compat_flags: 0,
                seq: h[2],
                sysid: h[3],
                compid: h[4],
                msg_id: u32::from(h[5]),
            }
        } else {
            if h[2] & !INCOMPAT_FLAG_SIGNED != 0 {
                return Err(FrameError::UnsupportedFlags(h[2]));
            }
            FrameHeader {
                version: MavVersion::V2,
                payload_len: h[1],
                incompat_flags: h[2],
                compat_flags: h[3],
                seq: h[4],
                sysid: h[5],
                compid: h[6],
                msg_id: u32::from_le_bytes([h[7], h[8], h[9], 0]),
            }
        };
        Ok(header)
    }

    /// Header length in bytes, magic included.
    pub fn header_len(&self) -> usize {
        match self.version {
            MavVersion::V1 => V1_HEADER_LEN,
            MavVersion::V2 => V2_HEADER_LEN,
        }
    }

    /// Whether a MAVLink 2 signature block follows the checksum.
    pub fn is_signed(&self) -> bool {
        self.incompat_flags & INCOMPAT_FLAG_SIGNED != 0
    }

    /// Total frame length: header, payload, checksum and, if signed, the signature block.
    pub fn frame_len(&self) -> usize {
        let signature = if self.is_signed() { SIGNATURE_LEN } else { 0 };
        self.header_len() + usize::from(self.payload_len) + CHECKSUM_LEN + signature
    }

    /// Whether the checksum at the end of `frame` (a whole frame) matches, given the crc_extra.
    pub(crate) fn crc_matches(&self, frame: &[u8], crc_extra: u8) -> bool {
        let crc_at = self.header_len() + usize::from(self.payload_len);
        match (frame.get(1..crc_at), frame.get(crc_at..crc_at + CHECKSUM_LEN)) {
            (Some(covered), Some(crc)) => {
                frame_crc(covered, crc_extra) == u16::from_le_bytes([crc[0], crc[1]])
            }
            _ => false,
        }
    }
}

/// Where a frame is addressed: read from the payload at the offsets the message table gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// 0 = broadcast.
    pub system: u8,
    /// 0 = any component of `system`.
    pub component: u8,
}

/// One whole frame: its bytes, its header, and whether its checksum could be verified.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    bytes: &'a [u8],
    header: FrameHeader,
    info: Option<MessageInfo>,
}

impl<'a> Frame<'a> {
    /// Checks that `bytes` is exactly one frame and, for message ids in `table`, that its checksum
    /// matches. Frames with unknown ids are accepted unchecked ([`Frame::is_checked`] is false).
    pub fn parse(bytes: &'a [u8], table: &MessageTable) -> Result<Self, FrameError> {
        let header = FrameHeader::parse(bytes)?;
        let expected = header.frame_len();
        if bytes.len() < expected {
            return Err(FrameError::Truncated { needed: expected, got: bytes.len() });
        }
        if bytes.len() > expected {
            return Err(FrameError::TrailingBytes { expected, got: bytes.len() });
        }
        let info = table.get(header.msg_id);
        if let Some(info) = info {
            if !header.crc_matches(bytes, info.crc_extra) {
                return Err(FrameError::BadCrc { msg_id: header.msg_id });
            }
        }
        Ok(Frame { bytes, header, info })
    }

    /// Builds the view without checks; the caller (the splitter) has verified the frame.
    pub(crate) fn new_unchecked(
        bytes: &'a [u8],
        header: FrameHeader,
        info: Option<MessageInfo>,
    ) -> Self {
        Frame { bytes, header, info }
    }

    /// The raw bytes, exactly as received (signature included).
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    pub fn header(&self) -> &FrameHeader {
        &self.header
    }

    /// Whether the message id is in the dialect, so the checksum was verified.
    pub fn is_checked(&self) -> bool {
        self.info.is_some()
    }

    /// The payload as sent (MAVLink 2 trims trailing zero bytes).
    pub fn payload(&self) -> &'a [u8] {
        let start = self.header.header_len();
        &self.bytes[start..start + usize::from(self.header.payload_len)]
    }

    /// The addressee for messages with a target_system field; `None` for broadcast-only messages and
    /// unknown ids. Fields trimmed away by MAVLink 2 read as 0, as the receiver would decode them.
    pub fn target(&self) -> Option<Target> {
        let info = self.info?;
        let payload = self.payload();
        let byte_at = |offset: u8| payload.get(usize::from(offset)).copied().unwrap_or(0);
        let system = byte_at(info.target_system_offset?);
        let component = info.target_component_offset.map_or(0, byte_at);
        Some(Target { system, component })
    }
}
