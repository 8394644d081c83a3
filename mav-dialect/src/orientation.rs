//! DISTANCE_SENSOR with the orientation a microphone array measured: the wall's normal (body FRD
//! azimuth and elevation) becomes either the nearest standard MAV_SENSOR_ORIENTATION or
//! MAV_SENSOR_ROTATION_CUSTOM with the MAVLink 2 `quaternion` field. No heap, no state.
//!
//! What the autopilots read (their sources, checked for this module):
//! - PX4 (`mavlink_receiver` -> `distance_sensor` uORB -> CollisionPrevention) copies
//!   `orientation` and `quaternion`; for ROTATION_CUSTOM it takes the sensor's yaw from the
//!   quaternion (`Eulerf(Quatf(q)).psi()`), otherwise from the orientation's fixed yaw.
//! - ArduPilot's rangefinder backend (RNGFNDn_TYPE = 10) accepts a DISTANCE_SENSOR only when its
//!   `orientation` equals RNGFNDn_ORIENT and never reads the quaternion; its proximity backend
//!   (PRXn_TYPE = 2) files orientations 0..=7 (YAW_0..YAW_315) into 45-degree sectors and
//!   PITCH_90 as the upward distance, and drops the rest (CUSTOM included). An ArduPilot user who
//!   wants the angle uses OBSTACLE_DISTANCE ([`crate::obstacle_distance`]) or
//!   [`OrientationPolicy::Configured`], which keeps RNGFNDn_ORIENT's orientation and reports the
//!   range along it.
//!
//! The quaternion (w, x, y, z; common.xml: "sensor orientation in vehicle body frame,
//! zero-rotation along the vehicle body x-axis") is the rotation yaw = azimuth, pitch =
//! elevation, roll = 0 (ZYX), which turns the body x-axis onto the reported direction.

use crate::distance_sensor::{distance_sensor_from_estimate, DistanceSensorConfig};
use crate::propsonar::{MavSensorOrientation, DISTANCE_SENSOR_DATA};

/// Default of [`OrientationPolicy::Measured`]'s threshold: 10 degrees. Within it the nearest
/// standard orientation is reported (and the range along it is at most 1 / cos(10 deg) = 1.5 %
/// longer than the normal distance); beyond it, ROTATION_CUSTOM with the quaternion.
pub const DEFAULT_CUSTOM_BEYOND_RAD: f32 = 10.0 * core::f32::consts::PI / 180.0;

/// Ranges are only reported along directions at most this far from the normal (85 deg): beyond,
/// the plane's intersection is more than 11 times the normal distance away and meaningless.
const MAX_OFF_NORMAL_COS: f32 = 0.087_155_74;

/// A wall plane the array measured: its normal (unit, body FRD, from the sensor to the wall) as
/// azimuth (+ right) and elevation (+ up), and the distance along the normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredWall {
    pub distance_m: f32,
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
}

impl MeasuredWall {
    /// The unit normal in body FRD (x forward, y right, z down).
    pub fn normal(&self) -> [f32; 3] {
        direction_from_angles(self.azimuth_rad, self.elevation_rad)
    }

    /// True when the distance and both angles are finite.
    pub fn is_finite(&self) -> bool {
        self.distance_m.is_finite()
            && self.azimuth_rad.is_finite()
            && self.elevation_rad.is_finite()
    }

    /// Distance from the sensor to the plane along the unit `direction` (body FRD), or None when
    /// the direction points away from the plane or grazes it (more than 85 deg off the normal).
    pub fn range_along(&self, direction: [f32; 3]) -> Option<f32> {
        let c = dot(self.normal(), direction);
        (c > MAX_OFF_NORMAL_COS).then(|| self.distance_m / c)
    }
}

/// Which orientation an array's DISTANCE_SENSOR reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OrientationPolicy {
    /// Always the configured orientation (RNGFNDn_ORIENT for ArduPilot), with the range to the
    /// measured plane along that orientation's axis.
    Configured,
    /// The measured normal: the nearest standard orientation (YAW_0..YAW_315, PITCH_90 up,
    /// PITCH_270 down) when the normal is within `custom_beyond_rad` of it, with the range along
    /// that axis; otherwise ROTATION_CUSTOM and the normal distance.
    Measured { custom_beyond_rad: f32 },
}

impl Default for OrientationPolicy {
    fn default() -> Self {
        Self::Measured { custom_beyond_rad: DEFAULT_CUSTOM_BEYOND_RAD }
    }
}

/// The standard orientations a measured normal may snap to, with their axes (body FRD).
const STANDARD: [(MavSensorOrientation, [f32; 3]); 10] = {
    use MavSensorOrientation as O;
    const H: f32 = core::f32::consts::FRAC_1_SQRT_2;
    [
        (O::MAV_SENSOR_ROTATION_NONE, [1.0, 0.0, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_45, [H, H, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_90, [0.0, 1.0, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_135, [-H, H, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_180, [-1.0, 0.0, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_225, [-H, -H, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_270, [0.0, -1.0, 0.0]),
        (O::MAV_SENSOR_ROTATION_YAW_315, [H, -H, 0.0]),
        (O::MAV_SENSOR_ROTATION_PITCH_90, [0.0, 0.0, -1.0]),
        (O::MAV_SENSOR_ROTATION_PITCH_270, [0.0, 0.0, 1.0]),
    ]
};

/// The axis (unit, body FRD) of a standard orientation; None for the others (rolls, CUSTOM).
pub fn orientation_axis(orientation: MavSensorOrientation) -> Option<[f32; 3]> {
    STANDARD.iter().find(|(o, _)| *o == orientation).map(|(_, axis)| *axis)
}

/// The standard orientation whose axis is nearest `direction` (unit), and the angle to it (rad).
pub fn nearest_standard(direction: [f32; 3]) -> (MavSensorOrientation, f32) {
    let mut best = STANDARD[0];
    for s in &STANDARD[1..] {
        if dot(s.1, direction) > dot(best.1, direction) {
            best = *s;
        }
    }
    (best.0, libm::acosf(dot(best.1, direction).clamp(-1.0, 1.0)))
}

/// Quaternion (w, x, y, z) of the rotation yaw = `azimuth_rad`, pitch = `elevation_rad`, roll = 0:
/// it turns the body x-axis onto [`direction_from_angles`]`(azimuth, elevation)`.
pub fn quaternion_from_angles(azimuth_rad: f32, elevation_rad: f32) -> [f32; 4] {
    let (sy, cy) = (libm::sinf(0.5 * azimuth_rad), libm::cosf(0.5 * azimuth_rad));
    let (sp, cp) = (libm::sinf(0.5 * elevation_rad), libm::cosf(0.5 * elevation_rad));
    [cp * cy, -sp * sy, sp * cy, cp * sy]
}

/// Unit vector (body FRD) at azimuth (+ right) and elevation (+ up).
pub fn direction_from_angles(azimuth_rad: f32, elevation_rad: f32) -> [f32; 3] {
    let (sa, ca) = (libm::sinf(azimuth_rad), libm::cosf(azimuth_rad));
    let (se, ce) = (libm::sinf(elevation_rad), libm::cosf(elevation_rad));
    [ce * ca, ce * sa, -se]
}

/// (azimuth, elevation) of a unit vector (body FRD).
pub fn angles_from_direction(u: [f32; 3]) -> (f32, f32) {
    (libm::atan2f(u[1], u[0]), libm::asinf((-u[2]).clamp(-1.0, 1.0)))
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// DISTANCE_SENSOR from an array estimate with a measured wall (see the module comment).
///
/// - the wall's angles not finite (the array did not resolve them), or the configured
///   orientation has no fixed axis under [`OrientationPolicy::Configured`]: exactly
///   [`distance_sensor_from_estimate`] with the normal distance;
/// - otherwise the reported axis per `policy`; `current_distance` is the range to the plane
///   along it (the normal distance for CUSTOM), out-of-range-high when the axis misses the plane;
///   the variance is scaled like the range (1 / cos^2); `quaternion` is the reported axis'
///   rotation.
pub fn oriented_distance_sensor(
    config: &DistanceSensorConfig,
    time_boot_ms: u32,
    wall: &MeasuredWall,
    quality: u8,
    variance_m2: f32,
    detected: bool,
    policy: OrientationPolicy,
) -> DISTANCE_SENSOR_DATA {
    let plain = || {
        distance_sensor_from_estimate(
            config,
            time_boot_ms,
            wall.distance_m,
            quality,
            variance_m2,
            detected,
        )
    };
    if !(wall.azimuth_rad.is_finite() && wall.elevation_rad.is_finite()) {
        return plain();
    }
    let normal = wall.normal();
    let (orientation, axis) = match policy {
        OrientationPolicy::Configured => match orientation_axis(config.orientation) {
            Some(axis) => (config.orientation, axis),
            None => return plain(),
        },
        OrientationPolicy::Measured { custom_beyond_rad } => {
            let (nearest, off) = nearest_standard(normal);
            match orientation_axis(nearest) {
                Some(axis) if off <= custom_beyond_rad => (nearest, axis),
                _ => (MavSensorOrientation::MAV_SENSOR_ROTATION_CUSTOM, normal),
            }
        }
    };
    let (range_m, hit) = match wall.range_along(axis) {
        Some(r) => (r, true),
        None => (f32::NAN, false),
    };
    let c = dot(normal, axis);
    let variance = if hit { variance_m2 / (c * c) } else { variance_m2 };
    let mut d = distance_sensor_from_estimate(
        &DistanceSensorConfig { orientation, ..*config },
        time_boot_ms,
        range_m,
        quality,
        variance,
        detected && hit,
    );
    let (az, el) = angles_from_direction(axis);
    d.quaternion = quaternion_from_angles(az, el);
    d
}
