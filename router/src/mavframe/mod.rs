//! MAVLink frames as raw bytes: wire constants, the header view, the X.25 checksum, the per-message
//! table (crc_extra, target offsets) and a splitter that cuts a byte stream into checked frames.
//!
//! Nothing here decodes payloads into messages: the router forwards frames byte for byte.

mod crc;
mod header;
mod splitter;
mod table;
#[cfg(test)]
mod tests;

pub use crc::{crc_x25, frame_crc};
pub use header::{Frame, FrameError, FrameHeader, MavVersion, Target};
pub use splitter::{FrameSplitter, SplitterStats};
pub use table::{MessageInfo, MessageTable};

/// Start-of-frame marker of MAVLink 1 (mavlink.io, "Packet Serialization").
pub const MAGIC_V1: u8 = 0xFE;
/// Start-of-frame marker of MAVLink 2.
pub const MAGIC_V2: u8 = 0xFD;
/// MAVLink 1 header: magic, len, seq, sysid, compid, msgid.
pub const V1_HEADER_LEN: usize = 6;
/// MAVLink 2 header: magic, len, incompat, compat, seq, sysid, compid, msgid (3 bytes).
pub const V2_HEADER_LEN: usize = 10;
/// Both versions end the frame with a little-endian CRC-16/MCRF4XX.
pub const CHECKSUM_LEN: usize = 2;
/// MAVLink 2 signature block: link id (1), timestamp (6), signature (6).
pub const SIGNATURE_LEN: usize = 13;
/// MAVLink 2 incompat flag: the frame carries a signature block.
pub const INCOMPAT_FLAG_SIGNED: u8 = 0x01;
/// The largest frame either version can produce (signed v2 with a 255-byte payload).
pub const MAX_FRAME_LEN: usize = V2_HEADER_LEN + 255 + CHECKSUM_LEN + SIGNATURE_LEN;
