//! Allocation-free MAVLink v1/v2 frame encoding into a caller's fixed-size buffer (never panics),
//! plus the frame layout constants the decoder shares. Signing is not done here (companion only).

use core::fmt;

use mavlink_core::{MavHeader, MavlinkVersion, Message};

/// Largest MAVLink frame: v2 STX + 9 header bytes + 255 payload + 2 CRC + 13 signature bytes.
/// rust-mavlink panics when it serialises into less, so every encode takes a buffer this big.
pub const MAX_FRAME_LEN: usize = 280;
/// Largest payload (the length field is one byte).
pub const MAX_PAYLOAD_LEN: usize = 255;
/// MAVLink 2 start-of-frame marker.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 1 start-of-frame marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 header length including STX (STX, len, incompat, compat, seq, sysid, compid, msgid x3).
pub const HEADER_LEN_V2: usize = 10;
/// MAVLink 1 header length including STX (STX, len, seq, sysid, compid, msgid).
pub const HEADER_LEN_V1: usize = 6;
/// CRC length (both versions).
pub const CRC_LEN: usize = 2;
/// Signature trailer of a signed MAVLink 2 frame (link id, 6-byte timestamp, 6-byte signature).
pub const SIGNATURE_LEN: usize = 13;
/// Incompatibility flag: the frame is signed (MAVLink 2 spec, the only flag defined).
pub const IFLAG_SIGNED: u8 = 0x01;

/// A buffer that holds any MAVLink frame.
pub type FrameBuf = [u8; MAX_FRAME_LEN];

/// Why a message could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// MAVLink 1 carries 8-bit message ids only.
    MessageIdTooLargeForV1 {
        /// The message's id.
        msg_id: u32,
    },
    /// System ids are 8 bits on the wire (32-bit ids are a rust-mavlink extension, not used here).
    SystemIdTooLarge {
        /// The header's system id.
        system_id: u32,
    },
    /// The caller's slice is shorter than the frame.
    BufferTooSmall {
        /// Bytes the frame needs.
        needed: usize,
        /// Bytes the slice has.
        got: usize,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MessageIdTooLargeForV1 { msg_id } => {
                write!(f, "message id {msg_id} does not fit MAVLink 1 (8-bit ids)")
            }
            Self::SystemIdTooLarge { system_id } => {
                write!(f, "system id {system_id} does not fit 8 bits")
            }
            Self::BufferTooSmall { needed, got } => {
                write!(f, "frame needs {needed} bytes, buffer has {got}")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// MAVLink's CRC-16/MCRF4XX (x25) over `data`, then over the message's CRC_EXTRA byte: the
/// table-free form of the MAVLink C library's `crc_accumulate`. The same value as
/// `mavlink_core::calculate_crc` (a test checks every length to 300 bytes and random data), whose
/// 512-byte lookup table is eight cache lines a frame reads when the caches are cold, as they
/// are for a router at 1k frames/s: in router/benches/router_core.rs this form saves about ten
/// last-level cache misses per frame against a few more instructions.
pub fn frame_crc(data: &[u8], crc_extra: u8) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data.iter().chain(core::iter::once(&crc_extra)) {
        let mut tmp = b ^ (crc as u8);
        tmp ^= tmp << 4;
        let t = u16::from(tmp);
        crc = (crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4);
    }
    crc
}

/// Encodes `message` as one unsigned frame into `out` and returns the frame length.
/// MAVLink 2 payloads are truncated of trailing zero bytes, as the spec requires.
pub fn encode<M: Message>(
    version: MavlinkVersion,
    header: MavHeader,
    message: &M,
    out: &mut FrameBuf,
) -> Result<usize, EncodeError> {
    let system_id = u8::try_from(header.system_id)
        .map_err(|_| EncodeError::SystemIdTooLarge { system_id: header.system_id })?;
    let msg_id = message.message_id();
    let header_len = match version {
        MavlinkVersion::V2 => HEADER_LEN_V2,
        MavlinkVersion::V1 => HEADER_LEN_V1,
    };
    // ser() panics unless it has the whole encoded length: give it MAX_PAYLOAD_LEN bytes.
    let payload_len = message.ser(version, &mut out[header_len..header_len + MAX_PAYLOAD_LEN]);
    // Payload lengths come from the XML and never exceed 255; the min() keeps the cast honest.
    let len_byte = payload_len.min(MAX_PAYLOAD_LEN) as u8;
    match version {
        MavlinkVersion::V2 => {
            let id = msg_id.to_le_bytes();
            out[..HEADER_LEN_V2].copy_from_slice(&[
                STX_V2,
                len_byte,
                0, // incompatibility flags: unsigned
                0, // compatibility flags
                header.sequence,
                system_id,
                header.component_id,
                id[0],
                id[1],
                id[2],
            ]);
        }
        MavlinkVersion::V1 => {
            let id =
                u8::try_from(msg_id).map_err(|_| EncodeError::MessageIdTooLargeForV1 { msg_id })?;
            out[..HEADER_LEN_V1].copy_from_slice(&[
                STX_V1,
                len_byte,
                header.sequence,
                system_id,
                header.component_id,
                id,
            ]);
        }
    }
    let crc_at = header_len + payload_len;
    let crc = frame_crc(&out[1..crc_at], M::extra_crc(msg_id));
    out[crc_at..crc_at + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    Ok(crc_at + CRC_LEN)
}

/// Like [`encode`], into a slice of any length: the frame is built on the stack and copied.
pub fn encode_into<M: Message>(
    version: MavlinkVersion,
    header: MavHeader,
    message: &M,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let mut frame = [0u8; MAX_FRAME_LEN];
    let len = encode(version, header, message, &mut frame)?;
    let got = out.len();
    let dest = out.get_mut(..len).ok_or(EncodeError::BufferTooSmall { needed: len, got })?;
    dest.copy_from_slice(&frame[..len]);
    Ok(len)
}

/// One sender (system id, component id) with its own sequence counter, as the firmware needs:
/// every frame it writes gets the next sequence number.
#[derive(Debug, Clone)]
pub struct FrameWriter {
    /// Sender system id (the vehicle's sysid, so QGroundControl shows the sensor).
    pub system_id: u8,
    /// Sender component id.
    pub component_id: u8,
    /// Protocol version of the frames written.
    pub version: MavlinkVersion,
    sequence: u8,
}

impl FrameWriter {
    /// A MAVLink 2 writer starting at sequence 0.
    pub const fn new(system_id: u8, component_id: u8) -> Self {
        Self { system_id, component_id, version: MavlinkVersion::V2, sequence: 0 }
    }

    /// Sequence number the next frame will carry.
    pub const fn next_sequence(&self) -> u8 {
        self.sequence
    }

    /// Encodes `message` into `out` with the next sequence number and returns the frame bytes.
    pub fn write<'b, M: Message>(
        &mut self,
        message: &M,
        out: &'b mut FrameBuf,
    ) -> Result<&'b [u8], EncodeError> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        let len = encode(self.version, header, message, out)?;
        self.sequence = self.sequence.wrapping_add(1);
        Ok(&out[..len])
    }
}
