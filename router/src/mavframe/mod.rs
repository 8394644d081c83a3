//! MAVLink frames as raw bytes for the router: the dialect's one frame layer (typed view, linear
//! scanner, mavlink-core's checksum) plus what routing needs on top: the per-message table
//! (crc_extra, target offsets), a frame view that knows its target, and a stream splitter.
//!
//! Nothing here decodes payloads into messages: the router forwards frames byte for byte.

mod routed;
mod splitter;
mod table;
#[cfg(test)]
mod tests;

pub use propsonar_dialect::frame::frame_crc;
pub use propsonar_dialect::frame_view::{FrameError, Header as FrameHeader};
pub use propsonar_dialect::MavlinkVersion as MavVersion;
pub use routed::{Frame, Target};
pub use splitter::{FrameSplitter, SplitterStats};
pub use table::{MessageInfo, MessageTable};

/// Start-of-frame marker of MAVLink 1 (mavlink.io, "Packet Serialization").
pub const MAGIC_V1: u8 = propsonar_dialect::frame::STX_V1;
/// Start-of-frame marker of MAVLink 2.
pub const MAGIC_V2: u8 = propsonar_dialect::frame::STX_V2;
/// MAVLink 1 header: magic, len, seq, sysid, compid, msgid.
pub const V1_HEADER_LEN: usize = propsonar_dialect::frame::HEADER_LEN_V1;
/// MAVLink 2 header: magic, len, incompat, compat, seq, sysid, compid, msgid (3 bytes).
pub const V2_HEADER_LEN: usize = propsonar_dialect::frame::HEADER_LEN_V2;
/// Both versions end the frame with a little-endian CRC-16/MCRF4XX.
pub const CHECKSUM_LEN: usize = propsonar_dialect::frame::CRC_LEN;
/// MAVLink 2 signature block: link id (1), timestamp (6), signature (6).
pub const SIGNATURE_LEN: usize = propsonar_dialect::frame::SIGNATURE_LEN;
/// MAVLink 2 incompat flag: the frame carries a signature block.
pub const INCOMPAT_FLAG_SIGNED: u8 = propsonar_dialect::frame::IFLAG_SIGNED;
/// The largest frame either version can produce (signed v2 with a 255-byte payload).
pub const MAX_FRAME_LEN: usize = propsonar_dialect::MAX_FRAME_LEN;
