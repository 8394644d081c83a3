//! The subset of the propsonar dialect the firmware speaks, as two small message sets over the
//! dialect's generated structs: what it decodes (parameter and command requests; every other id is
//! "unknown" and dropped by the decoder) and what it sends. Linking the full common.xml
//! `MavMessage` would put ~100 KiB of parsers for messages we never read into the 192 KiB ITCM.
//! Host tests decode our output with the full dialect, so the two cannot drift apart.

use propsonar_dialect::mavlink_core::error::ParserError;
use propsonar_dialect::mavlink_core::{MavlinkVersion, Message, MessageData};
use propsonar_dialect::propsonar::{
    AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA,
    HEARTBEAT_DATA, PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    PARAM_VALUE_DATA, PROPSONAR_DELAY_SERIES_DATA, PROPSONAR_RANGE_DATA, PROPSONAR_STATUS_DATA,
};
use propsonar_dialect::{DialectLengths, MavMessage};

macro_rules! message_set {
    ($(#[$doc:meta])* $name:ident { $($variant:ident($data:ty)),+ $(,)? }) => {
        $(#[$doc])*
        #[allow(non_camel_case_types, clippy::large_enum_variant)]
        #[derive(Debug, Clone, PartialEq)]
        pub enum $name {
            $($variant($data)),+
        }

        impl Message for $name {
            fn message_id(&self) -> u32 {
                match self { $(Self::$variant(_) => <$data as MessageData>::ID),+ }
            }
            fn message_name(&self) -> &'static str {
                match self { $(Self::$variant(_) => <$data as MessageData>::NAME),+ }
            }
            fn target_system_id(&self) -> Option<u8> {
                None
            }
            fn target_component_id(&self) -> Option<u8> {
                None
            }
            fn target_system_id_mut(&mut self) -> Option<&mut u8> {
                None
            }
            fn target_component_id_mut(&mut self) -> Option<&mut u8> {
                None
            }
            fn ser(&self, version: MavlinkVersion, bytes: &mut [u8]) -> usize {
                match self { $(Self::$variant(m) => m.ser(version, bytes)),+ }
            }
            fn parse(version: MavlinkVersion, msgid: u32, payload: &[u8]) -> Result<Self, ParserError> {
                match msgid {
                    $(<$data as MessageData>::ID => <$data as MessageData>::deser(version, payload).map(Self::$variant),)+
                    id => Err(ParserError::UnknownMessage { id }),
                }
            }
            fn message_id_from_name(name: &str) -> Option<u32> {
                $(if name == <$data as MessageData>::NAME { return Some(<$data as MessageData>::ID); })+
                None
            }
            fn default_message_from_id(id: u32) -> Option<Self> {
                match id {
                    $(<$data as MessageData>::ID => Some(Self::$variant(<$data>::default())),)+
                    _ => None,
                }
            }
            fn extra_crc(id: u32) -> u8 {
                match id {
                    $(<$data as MessageData>::ID => <$data as MessageData>::EXTRA_CRC,)+
                    _ => 0,
                }
            }
        }

        /// The set's messages' payload lengths (the scanner rejects impossible ones before any
        /// checksum): the full dialect's, for this set's ids only.
        impl DialectLengths for $name {
            fn v1_payload_len(id: u32) -> Option<u8> {
                match id {
                    $(<$data as MessageData>::ID => <MavMessage as DialectLengths>::v1_payload_len(id),)+
                    _ => None,
                }
            }
            fn max_payload_len(id: u32) -> Option<u8> {
                match id {
                    $(<$data as MessageData>::ID => <MavMessage as DialectLengths>::max_payload_len(id),)+
                    _ => None,
                }
            }
        }
    };
}

message_set! {
    /// Messages the sensor acts on.
    InMessage {
        PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA),
        PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA),
        PARAM_SET(PARAM_SET_DATA),
        COMMAND_LONG(COMMAND_LONG_DATA),
    }
}

message_set! {
    /// Messages the sensor sends.
    OutMessage {
        HEARTBEAT(HEARTBEAT_DATA),
        DISTANCE_SENSOR(DISTANCE_SENSOR_DATA),
        PROPSONAR_RANGE(PROPSONAR_RANGE_DATA),
        PROPSONAR_STATUS(PROPSONAR_STATUS_DATA),
        PROPSONAR_DELAY_SERIES(PROPSONAR_DELAY_SERIES_DATA),
        PARAM_VALUE(PARAM_VALUE_DATA),
        COMMAND_ACK(COMMAND_ACK_DATA),
        AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_dialect::{Decoder, FrameWriter, MavMessage, MAX_FRAME_LEN};

    /// `messages` as consecutive frames from `sender` (system id, component id).
    fn frames<M: Message>(sender: (u8, u8), messages: &[M]) -> Vec<u8> {
        let mut w = FrameWriter::new(sender.0, sender.1);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let mut bytes = Vec::new();
        for m in messages {
            bytes.extend_from_slice(w.write(m, &mut buf).expect("encodes"));
        }
        bytes
    }

    #[test]
    fn out_messages_decode_with_the_full_dialect() {
        let msg = OutMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: 1.5,
            param_count: 3,
            param_index: 2,
            ..Default::default()
        });
        let frame = frames((1, 158), &[msg]);
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&frame).collect();
        assert_eq!(got.len(), 1);
        match &got[0].as_ref().expect("valid").message {
            MavMessage::PARAM_VALUE(p) => {
                assert_eq!((p.param_value, p.param_count, p.param_index), (1.5, 3, 2))
            }
            other => panic!("decoded {other:?}"),
        }
    }

    #[test]
    fn in_set_drops_what_it_does_not_know() {
        let full = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 158,
        });
        let other = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let bytes = frames((255, 190), &[full, other]);
        let mut d = Decoder::<InMessage>::default();
        let got: Vec<_> = d.feed(&bytes).collect();
        assert_eq!(got.len(), 2);
        assert!(
            matches!(&got[0], Ok(f) if f.message == InMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 158 }))
        );
        assert!(got[1].is_err(), "HEARTBEAT is not in the firmware's input set");
        assert_eq!(d.stats().unknown_message, 1);
    }
}
