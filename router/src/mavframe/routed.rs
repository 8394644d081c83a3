//! One whole frame as the router sees it: the dialect's checked [`RawFrame`] view plus the message
//! table's facts, so the addressee can be read. If `Frame::parse` returned `Ok`, no accessor panics.

use propsonar_dialect::frame_view::{crc_matches, Frame as RawFrame};

use super::{FrameError, FrameHeader, MessageInfo, MessageTable};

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
    raw: RawFrame<&'a [u8]>,
    header: FrameHeader,
    info: Option<MessageInfo>,
}

impl<'a> Frame<'a> {
    /// Checks that `bytes` is exactly one frame and, for message ids in `table`, that its checksum
    /// matches. Frames with unknown ids are accepted unchecked ([`Frame::is_checked`] is false).
    pub fn parse(bytes: &'a [u8], table: &MessageTable) -> Result<Self, FrameError> {
        let raw = RawFrame::new_len_checked(bytes)?;
        let header = raw.header();
        let expected = header.frame_len();
        if bytes.len() > expected {
            return Err(FrameError::TrailingBytes { expected, got: bytes.len() });
        }
        let info = table.get(header.msg_id);
        if let Some(info) = info {
            if !crc_matches(&header, bytes, info.crc_extra) {
                return Err(FrameError::BadCrc { msg_id: header.msg_id });
            }
        }
        Ok(Frame { raw, header, info })
    }

    /// Builds the view over bytes the scanner has verified (length always; checksum if `info`).
    pub(crate) fn from_scanned(raw: RawFrame<&'a [u8]>, info: Option<MessageInfo>) -> Self {
        Frame { header: raw.header(), raw, info }
    }

    /// The raw bytes, exactly as received (signature included).
    pub fn bytes(&self) -> &'a [u8] {
        self.raw.into_inner()
    }

    /// The dialect's typed view (signature block, checksum, payload...).
    pub fn raw(&self) -> RawFrame<&'a [u8]> {
        self.raw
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
        &self.bytes()[start..start + usize::from(self.header.payload_len)]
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
