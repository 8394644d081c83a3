//! DISTANCE_SENSOR from an estimate, the way ArduPilot, PX4 and QGroundControl read it:
//! centimetres, out-of-range-high for "no wall", signal_quality 1..100, covariance in cm^2.
//! No heap, no state: the firmware and the simulated sensor call the same function.

use crate::propsonar::{MavDistanceSensor, MavSensorOrientation, DISTANCE_SENSOR_DATA};

/// Centimetres per metre (DISTANCE_SENSOR distances are cm).
const CM_PER_M: f32 = 100.0;
/// cm^2 per m^2 (DISTANCE_SENSOR covariance is cm^2).
const CM2_PER_M2: f32 = 10_000.0;
/// covariance value meaning "unknown" (common.xml: UINT8_MAX if unknown).
pub const COVARIANCE_UNKNOWN: u8 = u8::MAX;
/// Largest known covariance (255 is taken by "unknown").
pub const COVARIANCE_MAX_CM2: u8 = u8::MAX - 1;
/// signal_quality meaning "invalid signal" (common.xml: 0 unknown, 1 invalid, 100 perfect).
pub const SIGNAL_QUALITY_INVALID: u8 = 1;
/// signal_quality of a perfect signal.
pub const SIGNAL_QUALITY_MAX: u8 = 100;
/// Largest max_distance in cm that still leaves room for the max + 1 "no reading" value.
const MAX_DISTANCE_LIMIT_CM: u16 = u16::MAX - 1;

/// Static part of the sensor's DISTANCE_SENSOR messages (set from parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceSensorConfig {
    /// Shortest distance reported, m (readings below are clamped up to it).
    pub min_distance_m: f32,
    /// Longest distance reported, m (readings above become max + 1 cm: out of range high).
    pub max_distance_m: f32,
    /// Direction the sensor faces. Forward is MAV_SENSOR_ROTATION_NONE; ArduPilot, PX4 and
    /// QGroundControl all treat YAW_90 as right and YAW_270 as left, whatever common.xml says.
    pub orientation: MavSensorOrientation,
    /// Sensor instance id (PX4 replaces it with its own instance index).
    pub id: u8,
    /// Horizontal field of view, rad (0 = unknown).
    pub horizontal_fov_rad: f32,
    /// Vertical field of view, rad (0 = unknown).
    pub vertical_fov_rad: f32,
}

impl Default for DistanceSensorConfig {
    /// The parameter defaults of [`crate::params`]: 0.05-2 m, forward, id 0, FOV unknown.
    fn default() -> Self {
        Self {
            min_distance_m: crate::params::MIN_DIST_M.default,
            max_distance_m: crate::params::MAX_DIST_M.default,
            orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
            id: 0,
            horizontal_fov_rad: 0.0,
            vertical_fov_rad: 0.0,
        }
    }
}

impl DistanceSensorConfig {
    /// Facing right (ROTATION_YAW_90 in ArduPilot, PX4 and QGroundControl).
    pub const ORIENTATION_RIGHT: MavSensorOrientation =
        MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90;
    /// Facing left (ROTATION_YAW_270).
    pub const ORIENTATION_LEFT: MavSensorOrientation =
        MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_270;
    /// Facing forward (ROTATION_NONE), the default.
    pub const ORIENTATION_FORWARD: MavSensorOrientation =
        MavSensorOrientation::MAV_SENSOR_ROTATION_NONE;

    /// (min_distance, max_distance) in cm as sent: rounded, max at least min, max + 1 fits u16.
    pub fn limits_cm(&self) -> (u16, u16) {
        let max_cm = metres_to_cm(self.max_distance_m).min(MAX_DISTANCE_LIMIT_CM);
        let min_cm = metres_to_cm(self.min_distance_m).min(max_cm);
        (min_cm, max_cm)
    }
}

/// Rounds metres to whole centimetres, clamped to 0..=u16::MAX (NaN gives 0).
fn metres_to_cm(distance_m: f32) -> u16 {
    let cm = round_half_away(distance_m * CM_PER_M);
    if cm.is_nan() || cm <= 0.0 {
        0
    } else if cm >= f32::from(u16::MAX) {
        u16::MAX
    } else {
        cm as u16
    }
}

/// Rounds half away from zero (`f32::round` is std-only; this crate is no_std).
fn round_half_away(x: f32) -> f32 {
    if x.is_nan() || x.is_infinite() {
        return x;
    }
    // |x| < 2^23: adding 0.5 and truncating is exact; larger values are already integers.
    if x.abs() >= 8_388_608.0 {
        return x;
    }
    let t = (x.abs() + 0.5) as u32 as f32;
    if x < 0.0 {
        -t
    } else {
        t
    }
}

/// signal_quality from the estimator's quality 0..=100: 0 becomes 1 (invalid), 100 stays 100.
pub fn signal_quality_from_quality(quality: u8) -> u8 {
    quality.clamp(SIGNAL_QUALITY_INVALID, SIGNAL_QUALITY_MAX)
}

/// covariance in cm^2 from a variance in m^2: rounded, clamped to 0..=254, 255 when unknown
/// (NaN, infinite or negative).
pub fn covariance_from_variance(variance_m2: f32) -> u8 {
    if !variance_m2.is_finite() || variance_m2 < 0.0 {
        return COVARIANCE_UNKNOWN;
    }
    let cm2 = round_half_away(variance_m2 * CM2_PER_M2);
    if cm2 >= f32::from(COVARIANCE_MAX_CM2) {
        COVARIANCE_MAX_CM2
    } else {
        cm2 as u8
    }
}

/// Builds DISTANCE_SENSOR (type ULTRASOUND: acoustic) from one estimate.
///
/// - detected, finite distance: rounded to cm, clamped up to min_distance; beyond max_distance it
///   is reported as max_distance + 1 like no detection;
/// - no detection (or a non-finite distance): current_distance = max_distance + 1, which ArduPilot
///   reads as OutOfRangeHigh, signal_quality 1 (invalid), covariance 255 (unknown);
/// - quality 0..=100 -> signal_quality 1..=100; variance m^2 -> covariance cm^2.
pub fn distance_sensor_from_estimate(
    config: &DistanceSensorConfig,
    time_boot_ms: u32,
    distance_m: f32,
    quality: u8,
    variance_m2: f32,
    detected: bool,
) -> DISTANCE_SENSOR_DATA {
    let (min_cm, max_cm) = config.limits_cm();
    let out_of_range_cm = max_cm + 1;
    let reading_cm = if detected && distance_m.is_finite() {
        let cm = metres_to_cm(distance_m);
        if cm > max_cm {
            None
        } else {
            Some(cm.max(min_cm))
        }
    } else {
        None
    };
    let (current_distance, signal_quality, covariance) = match reading_cm {
        Some(cm) => {
            (cm, signal_quality_from_quality(quality), covariance_from_variance(variance_m2))
        }
        None => (out_of_range_cm, SIGNAL_QUALITY_INVALID, COVARIANCE_UNKNOWN),
    };
    DISTANCE_SENSOR_DATA {
        time_boot_ms,
        min_distance: min_cm,
        max_distance: max_cm,
        current_distance,
        mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
        id: config.id,
        orientation: config.orientation,
        covariance,
        horizontal_fov: config.horizontal_fov_rad,
        vertical_fov: config.vertical_fov_rad,
        // Only read for MAV_SENSOR_ROTATION_CUSTOM; zero means "invalid" per common.xml.
        quaternion: [0.0; 4],
        signal_quality,
    }
}
