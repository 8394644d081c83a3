#![cfg_attr(not(feature = "std"), no_std)]
//! propsonar's MAVLink dialect: the generated `propsonar` module (common.xml + PROPSONAR_STATUS and
//! PROPSONAR_DELAY_SERIES), plus allocation-free frame encoding/decoding and DISTANCE_SENSOR helpers
//! shared by the firmware (no_std) and the companion (`std`).

include!(concat!(env!("OUT_DIR"), "/dialect_module.rs"));

pub mod commands;
pub mod decoder;
pub mod delay_series;
pub mod distance_sensor;
pub mod frame;
pub mod heartbeat;
pub mod params;

pub use decoder::{DecodeError, DecodedFrame, Decoder, DecoderStats};
pub use distance_sensor::{distance_sensor_from_estimate, DistanceSensorConfig};
pub use frame::{encode, encode_into, EncodeError, FrameBuf, FrameWriter, MAX_FRAME_LEN};
pub use heartbeat::sensor_heartbeat;
pub use mavlink_core;
pub use mavlink_core::{MavHeader, MavlinkVersion, Message, MessageData};
pub use propsonar::MavMessage;

/// Message id of PROPSONAR_STATUS (see message_definitions/propsonar.xml).
pub const PROPSONAR_STATUS_ID: u32 = <propsonar::PROPSONAR_STATUS_DATA as MessageData>::ID;
/// Message id of PROPSONAR_DELAY_SERIES.
pub const PROPSONAR_DELAY_SERIES_ID: u32 =
    <propsonar::PROPSONAR_DELAY_SERIES_DATA as MessageData>::ID;
