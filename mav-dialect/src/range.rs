//! PROPSONAR_RANGE from an estimate: the full-resolution distance (float metres) that the sensor
//! sends beside every DISTANCE_SENSOR (whole centimetres), so that a companion controls on the
//! estimator's millimetres while the autopilot still reads DISTANCE_SENSOR. No heap, no state:
//! the firmware, `propsonar listen` and the simulated sensor call the same function.

use crate::distance_sensor::DistanceSensorConfig;
use crate::propsonar::PROPSONAR_RANGE_DATA;

/// One estimate as PROPSONAR_RANGE, reflector 0 of one (the one DISTANCE_SENSOR reports).
///
/// - detected, finite distance within the configured range: `distance_m` as estimated, with
///   `distance_std_m` = sqrt(variance) (NaN when the variance is unknown or negative);
/// - anything else (no detection, beyond max_distance, non-finite): distance and its std NaN,
///   `reflector_count` 0, quality 0;
/// - the direction fields are NaN: a two-microphone array does not measure the normal.
pub fn propsonar_range_from_estimate(
    config: &DistanceSensorConfig,
    time_usec: u64,
    estimate: &RangeEstimate,
) -> PROPSONAR_RANGE_DATA {
    let e = estimate;
    let valid = e.detected && e.distance_m.is_finite() && e.distance_m <= config.max_distance_m;
    let std_m = if e.variance_m2.is_finite() && e.variance_m2 >= 0.0 {
        libm::sqrtf(e.variance_m2)
    } else {
        f32::NAN
    };
    PROPSONAR_RANGE_DATA {
        time_usec,
        distance_m: if valid { e.distance_m } else { f32::NAN },
        distance_std_m: if valid { std_m } else { f32::NAN },
        delay_s: e.delay_s,
        azimuth_rad: f32::NAN,
        elevation_rad: f32::NAN,
        angle_std_rad: f32::NAN,
        quality: if valid { e.quality.min(100) } else { 0 },
        orientation: config.orientation,
        reflector: 0,
        reflector_count: u8::from(valid),
        mic_count: e.mic_count,
    }
}

/// What an array adds to PROPSONAR_RANGE: the measured normal and the orientation its
/// DISTANCE_SENSOR reports ([`crate::orientation::oriented_distance_sensor`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeDirection {
    /// Azimuth (+ right) and elevation (+ up) of the normal, body FRD (rad).
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
    /// One standard deviation of the direction (rad); NaN when unknown.
    pub angle_std_rad: f32,
    pub orientation: crate::propsonar::MavSensorOrientation,
}

/// [`propsonar_range_from_estimate`] with an array's direction: the orientation always, the
/// angles when the estimate is valid (NaN otherwise, like the distance).
pub fn propsonar_range_with_direction(
    config: &DistanceSensorConfig,
    time_usec: u64,
    estimate: &RangeEstimate,
    direction: &RangeDirection,
) -> PROPSONAR_RANGE_DATA {
    let mut range = propsonar_range_from_estimate(config, time_usec, estimate);
    range.orientation = direction.orientation;
    if range.reflector_count > 0 {
        range.azimuth_rad = direction.azimuth_rad;
        range.elevation_rad = direction.elevation_rad;
        range.angle_std_rad = direction.angle_std_rad;
    }
    range
}

/// What PROPSONAR_RANGE is built from (the estimator's output, as plain numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeEstimate {
    pub distance_m: f32,
    /// Echo delay the distance was computed from (s); NaN when unknown.
    pub delay_s: f32,
    /// 0..=100.
    pub quality: u8,
    /// Variance of distance_m (m^2); NaN when unknown.
    pub variance_m2: f32,
    pub detected: bool,
    /// Microphones the estimate used.
    pub mic_count: u8,
}

impl RangeEstimate {
    /// From the estimator's fields (dsp::Estimate's, in its order) and the array's mic count.
    pub const fn new(e: (f32, f32, u8, f32, bool), mic_count: u8) -> Self {
        let (distance_m, delay_s, quality, variance_m2, detected) = e;
        RangeEstimate { distance_m, delay_s, quality, variance_m2, detected, mic_count }
    }
}
