//! The payload lengths every message of the propsonar dialect may have: its MAVLink 1 length (the
//! base fields) and its MAVLink 2 maximum (base plus extension fields), from tables build.rs
//! generates out of mavlink-bindgen's parse of the dialect XML. The scanner rejects a candidate
//! announcing another MAVLink 1 length, or more than the MAVLink 2 maximum, before any checksum;
//! a lookup is a match (no message built per candidate).

use crate::frame_view::DialectLengths;
use crate::propsonar::MavMessage;

include!(concat!(env!("OUT_DIR"), "/message_lengths.rs"));

impl DialectLengths for MavMessage {
    #[inline]
    fn v1_payload_len(msg_id: u32) -> Option<u8> {
        v1_payload_len(msg_id)
    }

    #[inline]
    fn max_payload_len(msg_id: u32) -> Option<u8> {
        max_payload_len(msg_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::MAX_PAYLOAD_LEN;
    use mavlink_core::{MavlinkVersion, Message};

    /// A naive reference: serialise every known message with every payload byte set (a parse of
    /// 0xFF bytes, then MAVLink 2 serialisation, which trims only trailing zeros) and take the
    /// length. Messages whose fields cannot all be nonzero this way (enums refusing 0xFF) are
    /// checked against their default's length instead, which the maximum must bound.
    #[test]
    fn every_known_message_has_its_encoded_length_as_maximum() {
        for &id in MavMessage::all_ids() {
            let max = usize::from(max_payload_len(id).expect("a known id has a maximum"));
            assert!((1..=MAX_PAYLOAD_LEN).contains(&max), "id {id}: {max}");
            let mut buf = [0u8; 280];
            let full = [0xFF_u8; MAX_PAYLOAD_LEN];
            let len = match MavMessage::parse(MavlinkVersion::V2, id, &full) {
                Ok(message) => message.ser(MavlinkVersion::V2, &mut buf),
                Err(_) => {
                    let default = MavMessage::default_message_from_id(id).expect("known id");
                    let len = default.ser(MavlinkVersion::V2, &mut buf);
                    assert!(len <= max, "id {id}: default {len} > max {max}");
                    continue;
                }
            };
            assert_eq!(len, max, "id {id}: a payload of all-ones fields");
        }
    }

    /// The MAVLink 1 length is what MAVLink 1 serialisation of the message writes (the base
    /// fields, never trimmed), for every known message.
    #[test]
    fn every_known_message_has_its_mavlink1_serialised_length() {
        for &id in MavMessage::all_ids() {
            let default = MavMessage::default_message_from_id(id).expect("known id");
            let mut buf = [0u8; 280];
            let len = default.ser(MavlinkVersion::V1, &mut buf);
            assert_eq!(v1_payload_len(id).map(usize::from), Some(len), "id {id}");
        }
    }

    #[test]
    fn unknown_ids_have_no_lengths() {
        assert_eq!(max_payload_len(60_000), None);
        assert_eq!(max_payload_len(u32::MAX), None);
        assert_eq!(v1_payload_len(60_000), None);
        assert_eq!((v1_payload_len(0), v1_payload_len(132)), (Some(9), Some(14)));
        // HEARTBEAT: 9 bytes, no extensions; DISTANCE_SENSOR: 14 base + 25 extension bytes.
        assert_eq!(max_payload_len(0), Some(9));
        assert_eq!(max_payload_len(132), Some(39));
    }
}
