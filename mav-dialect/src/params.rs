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

/// Shorthand for the table below: a writable INT32 parameter.
const fn int(
    name: &'static str,
    default: f32,
    min: f32,
    max: f32,
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    ParamDef { kind: ParamKind::Int32, ..real(name, default, min, max, units, description) }
}

/// Shorthand for the table below: a writable REAL32 parameter.
const fn real(
    name: &'static str,
    default: f32,
    min: f32,
    max: f32,
    units: &'static str,
    description: &'static str,
) -> ParamDef {
    let kind = ParamKind::Real32;
    ParamDef { name, kind, default, min, max, units, read_only: false, description }
}

/// Delay estimator: 0 = beam (paper, Algorithm 1), 1 = channel (baseline). PROPSONAR_METHOD values.
pub const METHOD: ParamDef = int("PSN_METHOD", 0.0, 0.0, 1.0, "", "Estimator: 0 beam, 1 channel");
/// Distance extraction: 0 = paper (top-3 bins), 1 = tracked (default). PROPSONAR_EXTRACTION values.
pub const EXTRACT: ParamDef =
    int("PSN_EXTRACT", 1.0, 0.0, 1.0, "", "Extraction: 0 paper, 1 tracked");
/// Samples per mic per frame, a power of two 512..=4096 (dsp's EstimatorConfig range).
pub const FRAME_LEN: ParamDef =
    int("PSN_FRAME_LEN", 2048.0, 512.0, 4096.0, "", "Frame length, power of two");
/// Frames averaged in the cross-spectral density (beam method's moving average).
pub const CSD_FRAMES: ParamDef = int(
    "PSN_CSD_FRAMES",
    6.0,
    1.0,
    64.0,
    "",
    "CSD average length (frames; exponential, alpha = 2/(n+1))",
);
/// Beam look direction towards the wall: azimuth from the array axis (x, forward), degrees.
pub const LOOK_WALL_DEG: ParamDef =
    real("PSN_LOOK_WALL", 0.0, -180.0, 180.0, "deg", "Wall look direction");
/// Beam look direction towards the propellers (the direct sound to null), degrees.
pub const LOOK_PROP_DEG: ParamDef =
    real("PSN_LOOK_PROP", 180.0, -180.0, 180.0, "deg", "Propeller look direction");
/// DISTANCE_SENSOR rate. Autopilots time a reading out after 500 ms: 10 Hz or more.
pub const RATE_HZ: ParamDef = real("PSN_RATE_HZ", 20.0, 10.0, 50.0, "Hz", "DISTANCE_SENSOR rate");
// Autopilots drop a rangefinder reading 500 ms after the last message: never allow slower.
const _: () = assert!(RATE_HZ.min >= 10.0);
/// PROPSONAR_STATUS rate (0 = off).
pub const STATUS_RATE_HZ: ParamDef =
    real("PSN_STAT_RATE", 1.0, 0.0, 10.0, "Hz", "PROPSONAR_STATUS rate");
/// DISTANCE_SENSOR.orientation (MAV_SENSOR_ORIENTATION): 0 forward, 2 right (YAW_90), 6 left
/// (YAW_270), 4 back, 24 up, 25 down.
pub const ORIENT: ParamDef =
    int("PSN_ORIENT", 0.0, 0.0, 39.0, "", "Sensor orientation (MAV_SENSOR_ORIENTATION)");
/// DISTANCE_SENSOR.id (instance).
pub const SENSOR_ID: ParamDef = int("PSN_SENSOR_ID", 0.0, 0.0, 255.0, "", "DISTANCE_SENSOR id");
/// Shortest distance reported (min_distance), m. ArduPilot takes it from the message if nonzero.
pub const MIN_DIST_M: ParamDef = real("PSN_MIN_DIST", 0.05, 0.0, 10.0, "m", "Minimum distance");
/// Longest distance reported (max_distance), m; readings beyond are max + 1 cm (out of range).
pub const MAX_DIST_M: ParamDef = real("PSN_MAX_DIST", 2.0, 0.1, 20.0, "m", "Maximum distance");
/// MAVLink system id of the sensor: the vehicle's sysid so QGroundControl shows the sensor.
pub const SYSID: ParamDef = int("PSN_SYSID", 1.0, 1.0, 255.0, "", "MAVLink system id (vehicle's)");
/// MAVLink component id of the sensor (default MAV_COMP_ID_PERIPHERAL = 158).
pub const COMPID: ParamDef = int("PSN_COMPID", 158.0, 1.0, 255.0, "", "MAVLink component id");
/// Serial baud rate of the MAVLink port (8N1). 115200 is a common autopilot SERIALn_BAUD setting.
pub const BAUD: ParamDef = int("PSN_BAUD", 115_200.0, 9600.0, 2_000_000.0, "", "Serial baud rate");
/// Speed of sound, m/s (DESIGN.md geometry file default).
pub const SOUND_SPEED: ParamDef =
    real("PSN_SOUND_SPD", 343.0, 300.0, 370.0, "m/s", "Speed of sound");
/// Mic 0 (front, wall side) position in the body frame (FRD), m; mic 1 is its mirror through
/// the array centre (the two mics are 15 mm apart on x by default).
pub const MIC_X_M: ParamDef =
    real("PSN_MIC_X", 0.0075, -0.1, 0.1, "m", "Front mic x from array centre");
/// Sensor (array centre) position on the vehicle, FRD body frame, x (as ArduPilot's RNGFNDn_POS_X).
pub const POS_X_M: ParamDef = real("PSN_POS_X", 0.0, -5.0, 5.0, "m", "Array position x (FRD)");
/// Array centre position, y (right).
pub const POS_Y_M: ParamDef = real("PSN_POS_Y", 0.0, -5.0, 5.0, "m", "Array position y (FRD)");
/// Array centre position, z (down).
pub const POS_Z_M: ParamDef = real("PSN_POS_Z", 0.0, -5.0, 5.0, "m", "Array position z (FRD)");
/// Number of propellers used by the geometry-aware delay model (PSN_PRPn_X/Y/Z, n = 1..=count).
pub const PROP_COUNT: ParamDef =
    int("PSN_PROP_CNT", 4.0, 0.0, 8.0, "", "Propellers in the geometry");
/// Stream PROPSONAR_DELAY_SERIES: 0 off, 1 on.
pub const DS_ENABLE: ParamDef =
    int("PSN_DS_ENABLE", 1.0, 0.0, 1.0, "", "Delay series stream on/off");
/// Delay series rate (series per second). Default 5 Hz fits 57600 baud, see crate docs.
pub const DS_RATE_HZ: ParamDef = real("PSN_DS_RATE", 5.0, 0.5, 50.0, "Hz", "Delay series rate");
/// Elements per delay series (lags between PSN_MIN_DIST and PSN_MAX_DIST, max-pooled). 128 = one
/// message per series.
pub const DS_LEN: ParamDef = int("PSN_DS_LEN", 128.0, 8.0, 4096.0, "", "Delay series elements");
/// The one system id besides the vehicle's (PSN_SYSID: autopilot, companion) allowed to change
/// parameters, reboot or calibrate the sensor; default 255, the ground station's. 0: none.
pub const CMD_SYSID: ParamDef =
    int("PSN_CMD_SYSID", 255.0, 0.0, 255.0, "", "Extra sysid allowed to set/reboot/calibrate");
/// Free-field calibration state (read-only): 0 none, 1 running, 2 done, 3 failed.
pub const CAL_STATE: ParamDef = ParamDef {
    read_only: true,
    ..int("PSN_CAL_STATE", 0.0, 0.0, 3.0, "", "Calibration: 0 none 1 running 2 done 3 failed")
};

/// Propeller positions, FRD body frame relative to the array centre, m: PSN_PRPn_{X,Y,Z} for
/// n = 1..=8. Defaults are the paper vehicle of `propsonar_dsp::Geometry::paper_vehicle()` for
/// 1..=4 (front pair at x = -0.3575 m, rear pair at x = -0.6775 m, y = -/+0.16 m: all four are
/// behind the array, on a square frame) and 0 for 5..=8.
pub const PROP_POSITIONS: [[ParamDef; 3]; 8] = {
    const fn p(name: &'static str, default: f32) -> ParamDef {
        real(name, default, -5.0, 5.0, "m", "Propeller position (FRD)")
    }
    [
        [p("PSN_PRP1_X", -0.3575), p("PSN_PRP1_Y", -0.16), p("PSN_PRP1_Z", 0.0)],
        [p("PSN_PRP2_X", -0.3575), p("PSN_PRP2_Y", 0.16), p("PSN_PRP2_Z", 0.0)],
        [p("PSN_PRP3_X", -0.6775), p("PSN_PRP3_Y", -0.16), p("PSN_PRP3_Z", 0.0)],
        [p("PSN_PRP4_X", -0.6775), p("PSN_PRP4_Y", 0.16), p("PSN_PRP4_Z", 0.0)],
        [p("PSN_PRP5_X", 0.0), p("PSN_PRP5_Y", 0.0), p("PSN_PRP5_Z", 0.0)],
        [p("PSN_PRP6_X", 0.0), p("PSN_PRP6_Y", 0.0), p("PSN_PRP6_Z", 0.0)],
        [p("PSN_PRP7_X", 0.0), p("PSN_PRP7_Y", 0.0), p("PSN_PRP7_Z", 0.0)],
        [p("PSN_PRP8_X", 0.0), p("PSN_PRP8_Y", 0.0), p("PSN_PRP8_Z", 0.0)],
    ]
};

/// Every parameter, in PARAM_VALUE.param_index order (param_count = ALL.len()).
pub const ALL: [ParamDef; 50] = {
    let head = [
        METHOD,
        EXTRACT,
        FRAME_LEN,
        CSD_FRAMES,
        LOOK_WALL_DEG,
        LOOK_PROP_DEG,
        RATE_HZ,
        STATUS_RATE_HZ,
        ORIENT,
        SENSOR_ID,
        MIN_DIST_M,
        MAX_DIST_M,
        SYSID,
        COMPID,
        BAUD,
        SOUND_SPEED,
        MIC_X_M,
        POS_X_M,
        POS_Y_M,
        POS_Z_M,
        PROP_COUNT,
        DS_ENABLE,
        DS_RATE_HZ,
        DS_LEN,
        CAL_STATE,
        CMD_SYSID,
    ];
    let mut all = [METHOD; 50];
    let mut i = 0;
    while i < head.len() {
        all[i] = head[i];
        i += 1;
    }
    let mut p = 0;
    while p < PROP_POSITIONS.len() {
        let mut axis = 0;
        while axis < 3 {
            all[head.len() + p * 3 + axis] = PROP_POSITIONS[p][axis];
            axis += 1;
        }
        p += 1;
    }
    all
};
