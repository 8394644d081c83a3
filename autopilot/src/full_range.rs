//! The sensor's full-resolution range (PROPSONAR_RANGE, float metres) as a controller sample, and
//! when it stands in for DISTANCE_SENSOR: the sensor sends both for every estimate, the session
//! controls on PROPSONAR_RANGE while it keeps coming and falls back to DISTANCE_SENSOR's whole
//! centimetres otherwise (another sensor, an older firmware, a lost stream).

use propsonar_control::inputs::RangeSample;
use propsonar_dialect::propsonar::{MavSensorOrientation, PROPSONAR_RANGE_DATA};

/// DISTANCE_SENSOR from a sensor whose PROPSONAR_RANGE arrived this recently is the same estimate
/// in centimetres and is not used (s): five frames at the sensor's slowest 10 Hz.
pub const FULL_RANGE_FRESH_S: f64 = 0.5;
/// signal_quality of an invalid reading (DISTANCE_SENSOR's convention, 1 = invalid).
const INVALID_QUALITY: u8 = 1;

/// PROPSONAR_RANGE as a forward range sample: reflector 0 only (the one DISTANCE_SENSOR reports);
/// None for another reflector or orientation. No detection comes back as an invalid sample
/// (NaN distance, quality 1), which the controller rejects.
pub fn full_range_sample(r: &PROPSONAR_RANGE_DATA) -> Option<RangeSample> {
    if r.orientation != MavSensorOrientation::MAV_SENSOR_ROTATION_NONE || r.reflector != 0 {
        return None;
    }
    let valid = r.reflector_count > 0 && r.distance_m.is_finite() && r.distance_m > 0.0;
    if !valid {
        return Some(RangeSample {
            distance_m: f64::NAN,
            quality: INVALID_QUALITY,
            variance_m2: None,
        });
    }
    let std_m = f64::from(r.distance_std_m);
    Some(RangeSample {
        distance_m: f64::from(r.distance_m),
        quality: r.quality.clamp(INVALID_QUALITY, 100),
        variance_m2: (std_m.is_finite() && std_m >= 0.0).then_some(std_m * std_m),
    })
}
