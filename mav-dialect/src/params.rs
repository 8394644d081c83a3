//! The sensor's parameters, served with the standard MAVLink PARAM protocol (PARAM_REQUEST_LIST,
//! PARAM_REQUEST_READ, PARAM_SET -> PARAM_VALUE): names (16 characters at most), types, ranges,
//! defaults. The firmware stores them; ground stations and the companion read and set them.
//!
//! Values travel as PARAM_VALUE.param_value (f32) with param_type INT32 or REAL32; INT32 values are
//! C-cast to float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST, as ArduPilot does, and what
//! MAVProxy and pymavlink's mavparm assume); every INT32 range here is exact in an f32 (< 2^24).
//! See [`ParamDef::encode_value`] and [`PARAM_ENCODING`]. Set values outside [min, max] are rejected (PARAM_VALUE with the
//! old value is the reply, as in the PARAM protocol). Changes to FRAME_LEN, METHOD, SYSID, COMPID
//! and BAUD take effect after MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (see [`crate::commands`]).

use crate::propsonar::{MavParamType, MavProtocolCapability};

/// The parameter value encoding the sensor uses, to advertise in AUTOPILOT_VERSION.capabilities.
pub const PARAM_ENCODING: MavProtocolCapability =
    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST;
/// Integers up to this magnitude are exact in an f32 (24-bit significand): the C-cast limit.
const F32_EXACT_INT: f32 = 16_777_216.0;

/// Longest parameter name (PARAM_VALUE.param_id is char[16], not NUL-terminated when full).
pub const PARAM_NAME_MAX_LEN: usize = 16;

/// One parameter: what it means and which values it takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamDef {
    /// Name on the wire (ASCII, at most 16 characters).
    pub name: &'static str,
    /// INT32 (integers, enums, booleans 0/1) or REAL32.
    pub kind: ParamKind,
    /// Value after a reset.
    pub default: f32,
    /// Smallest accepted value.
    pub min: f32,
    /// Largest accepted value.
    pub max: f32,
    /// Unit ("" for enums and counts).
    pub units: &'static str,
    /// Read-only parameters reject PARAM_SET (the firmware reports them).
    pub read_only: bool,
    /// One line for a ground station's parameter list.
    pub description: &'static str,
}

/// How a parameter is typed on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// MAV_PARAM_TYPE_INT32.
    Int32,
    /// MAV_PARAM_TYPE_REAL32.
    Real32,
}

impl ParamKind {
    /// The MAV_PARAM_TYPE sent in PARAM_VALUE.
    pub const fn mav_param_type(self) -> MavParamType {
        match self {
            Self::Int32 => MavParamType::MAV_PARAM_TYPE_INT32,
            Self::Real32 => MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }
}

impl ParamDef {
    /// True if `value` is within [min, max] (and an integer for INT32 parameters).
    pub fn accepts(&self, value: f32) -> bool {
        let in_range = value >= self.min && value <= self.max;
        match self.kind {
            ParamKind::Real32 => in_range && value.is_finite(),
            ParamKind::Int32 => {
                in_range && value.abs() < F32_EXACT_INT && value == (value as i32) as f32
            }
        }
    }

    /// PARAM_VALUE.param_value for `value` (C-cast: INT32 values are the integer as a float).
    pub fn encode_value(&self, value: f32) -> f32 {
        match self.kind {
            ParamKind::Real32 => value,
            ParamKind::Int32 => (value as i32) as f32,
        }
    }

    /// The value a PARAM_SET.param_value asks for, or None if this parameter cannot take it
    /// (out of range, not finite, a fraction for INT32, or read-only).
    pub fn decode_set(&self, wire: f32) -> Option<f32> {
        (!self.read_only && self.accepts(wire)).then_some(wire)
    }

    /// param_id bytes: the name, NUL-padded to 16 bytes.
    pub fn param_id(&self) -> [u8; PARAM_NAME_MAX_LEN] {
        param_id_bytes(self.name)
    }
}

/// NUL-pads `name` to a 16-byte param_id (longer names are cut; [`ALL`] has none).
pub fn param_id_bytes(name: &str) -> [u8; PARAM_NAME_MAX_LEN] {
    let mut id = [0u8; PARAM_NAME_MAX_LEN];
    let n = name.len().min(PARAM_NAME_MAX_LEN);
    id[..n].copy_from_slice(&name.as_bytes()[..n]);
    id
}

/// Looks a parameter up by its param_id bytes (NUL-padded or full 16 bytes).
pub fn find(param_id: &[u8]) -> Option<&'static ParamDef> {
    let end = param_id.iter().position(|&b| b == 0).unwrap_or(param_id.len());
    let name = &param_id[..end];
    ALL.iter().find(|def| def.name.as_bytes() == name)
}

/// Index of a parameter in [`ALL`] (PARAM_VALUE.param_index), by name.
pub fn index_of(name: &str) -> Option<u16> {
    ALL.iter().position(|def| def.name == name).and_then(|i| u16::try_from(i).ok())
}

// The table itself: one `pub const NAME: ParamDef` per row of params.txt, and `ALL`.
include!(concat!(env!("OUT_DIR"), "/params_table.rs"));

// Autopilots drop a rangefinder reading 500 ms after the last message: never allow slower.
const _: () = assert!(RATE_HZ.min >= 10.0);

/// Propeller positions, FRD body frame relative to the array centre, m: PSN_PRPn_{X,Y,Z} for
/// n = 1..=8, the last 24 rows of [`ALL`]. Defaults are the paper vehicle of
/// `propsonar_dsp::Geometry::paper_vehicle()` for 1..=4 (front pair at x = -0.3575 m, rear pair at
/// x = -0.6775 m, y = -/+0.16 m: all four are behind the array, on a square frame) and 0 for 5..=8.
pub const PROP_POSITIONS: [[ParamDef; 3]; 8] = {
    let first = ALL.len() - 24;
    let mut positions = [[METHOD; 3]; 8];
    let mut i = 0;
    while i < 24 {
        positions[i / 3][i % 3] = ALL[first + i];
        i += 1;
    }
    positions
};
