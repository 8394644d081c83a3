//! DISTANCE_SENSOR with a measured wall normal: the quaternion turns the body x-axis onto the
//! reported direction and gives PX4's yaw (checked against an f64 rotation, not the builder's
//! formula), the nearest standard orientation within the threshold with the range along its axis
//! (against a bisection along the ray), ROTATION_CUSTOM beyond it, the configured orientation
//! kept when asked, and the unresolved case identical to the two-mic builder. Plus PROPSONAR_RANGE
//! with the direction and an encode/decode round trip.

use propsonar_dialect::orientation::{nearest_standard, quaternion_from_angles};
use propsonar_dialect::propsonar::MavSensorOrientation as O;
use propsonar_dialect::{
    distance_sensor_from_estimate, encode, oriented_distance_sensor,
    propsonar_range_with_direction, Decoder, DistanceSensorConfig, FrameBuf, MavHeader, MavMessage,
    MavlinkVersion, MeasuredWall, OrientationPolicy, RangeDirection, RangeEstimate,
};

fn config() -> DistanceSensorConfig {
    DistanceSensorConfig { min_distance_m: 0.05, max_distance_m: 3.0, ..Default::default() }
}

fn wall(distance_m: f32, az_deg: f32, el_deg: f32) -> MeasuredWall {
    MeasuredWall {
        distance_m,
        azimuth_rad: az_deg.to_radians(),
        elevation_rad: el_deg.to_radians(),
    }
}

/// v rotated by the unit quaternion q (w, x, y, z), in f64: v' = q v q*.
fn rotate(q: [f32; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q.map(f64::from);
    let mul = |a: [f64; 4], b: [f64; 4]| {
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    };
    let r = mul(mul([w, x, y, z], [0.0, v[0], v[1], v[2]]), [w, -x, -y, -z]);
    [r[1], r[2], r[3]]
}

/// Body FRD unit vector at azimuth (+ right) and elevation (+ up), in f64.
fn direction(az_deg: f64, el_deg: f64) -> [f64; 3] {
    let (a, e) = (az_deg.to_radians(), el_deg.to_radians());
    [e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()]
}

/// Range from the origin along unit `s` to the plane {x : n.x = d}, by bisection on the ray
/// (no division by n.s): None when the ray does not cross the plane within 100 m.
fn range_by_bisection(n: [f64; 3], d: f64, s: [f64; 3]) -> Option<f64> {
    let side = |t: f64| n[0] * t * s[0] + n[1] * t * s[1] + n[2] * t * s[2] - d;
    crate::reference::ray_crossing(side)
}

#[test]
fn the_quaternion_turns_the_body_x_axis_onto_the_direction_and_carries_px4s_yaw() {
    for az in [-170.0, -60.0, -12.5, 0.0, 7.0, 45.0, 90.0, 135.0] {
        for el in [-60.0, -20.0, 0.0, 15.0, 45.0] {
            let q = quaternion_from_angles((az as f32).to_radians(), (el as f32).to_radians());
            let norm: f32 = q.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-5, "|q| {norm}");
            let got = rotate(q, [1.0, 0.0, 0.0]);
            let want = direction(az, el);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-5, "az {az} el {el}: {got:?} vs {want:?}");
            }
            // PX4: Eulerf(Quatf(q)).psi() = atan2(2(wz + xy), 1 - 2(y^2 + z^2)).
            let [w, x, y, z] = q.map(f64::from);
            let psi = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
            assert!((psi.to_degrees() - az).abs() < 1e-3, "az {az} el {el}: psi {psi}");
        }
    }
}

#[test]
fn a_normal_near_a_standard_axis_reports_it_and_the_range_along_it() {
    let policy = OrientationPolicy::default();
    for (az, el, want) in [
        (0.0, 0.0, O::MAV_SENSOR_ROTATION_NONE),
        (8.0, 0.0, O::MAV_SENSOR_ROTATION_NONE),
        (-6.0, 5.0, O::MAV_SENSOR_ROTATION_NONE),
        (48.0, 0.0, O::MAV_SENSOR_ROTATION_YAW_45),
        (88.0, -3.0, O::MAV_SENSOR_ROTATION_YAW_90),
        (-90.0, 0.0, O::MAV_SENSOR_ROTATION_YAW_270),
        (10.0, 85.0, O::MAV_SENSOR_ROTATION_PITCH_90),
        (0.0, -88.0, O::MAV_SENSOR_ROTATION_PITCH_270),
    ] {
        let w = wall(1.2, az, el);
        let d = oriented_distance_sensor(&config(), 7, &w, 90, 1e-4, true, policy);
        assert_eq!(d.orientation, want, "az {az} el {el}");
        let axis = rotate(d.quaternion, [1.0, 0.0, 0.0]);
        let reference = range_by_bisection(direction(az as f64, el as f64), 1.2, axis)
            .expect("a near-normal axis hits the plane");
        assert_eq!(d.current_distance, (reference * 100.0).round() as u16, "az {az} el {el}");
        assert_eq!((d.signal_quality, d.time_boot_ms), (90, 7));
    }
}

#[test]
fn beyond_the_threshold_the_orientation_is_custom_with_the_normal_distance() {
    let policy = OrientationPolicy::Measured { custom_beyond_rad: 10f32.to_radians() };
    for (az, el) in [(15.0, 0.0), (-20.0, 0.0), (30.0, 10.0), (0.0, -25.0), (67.0, 0.0)] {
        let d = oriented_distance_sensor(&config(), 0, &wall(0.8, az, el), 80, 4e-4, true, policy);
        assert_eq!(d.orientation, O::MAV_SENSOR_ROTATION_CUSTOM, "az {az} el {el}");
        assert_eq!(d.current_distance, 80, "the normal distance");
        assert_eq!(d.covariance, 4, "the normal distance's variance, cm^2");
        let axis = rotate(d.quaternion, [1.0, 0.0, 0.0]);
        let want = direction(az as f64, el as f64);
        for k in 0..3 {
            assert!((axis[k] - want[k]).abs() < 1e-5, "az {az} el {el}: {axis:?}");
        }
    }
    // The threshold is the boundary: 9 deg stays standard, 11 deg does not.
    let at = |az: f32| {
        oriented_distance_sensor(&config(), 0, &wall(1.0, az, 0.0), 80, 0.0, true, policy)
    };
    assert_eq!(at(9.0).orientation, O::MAV_SENSOR_ROTATION_NONE);
    assert_eq!(at(11.0).orientation, O::MAV_SENSOR_ROTATION_CUSTOM);
}

#[test]
fn the_configured_policy_keeps_the_orientation_and_reports_the_range_along_it() {
    let right = DistanceSensorConfig { orientation: O::MAV_SENSOR_ROTATION_YAW_90, ..config() };
    for az in [60.0f32, 75.0, 90.0, 110.0, 130.0] {
        let w = wall(0.9, az, 0.0);
        let d =
            oriented_distance_sensor(&right, 0, &w, 80, 1e-4, true, OrientationPolicy::Configured);
        assert_eq!(d.orientation, O::MAV_SENSOR_ROTATION_YAW_90, "az {az}");
        let reference =
            range_by_bisection(direction(az as f64, 0.0), 0.9, [0.0, 1.0, 0.0]).expect("hits");
        assert_eq!(d.current_distance, (reference * 100.0).round() as u16, "az {az}");
    }
    // The right axis misses a wall straight ahead: out of range high, invalid.
    let d = oriented_distance_sensor(
        &right,
        0,
        &wall(0.9, 0.0, 0.0),
        80,
        1e-4,
        true,
        OrientationPolicy::Configured,
    );
    assert_eq!(d.current_distance, d.max_distance + 1);
    assert_eq!(d.signal_quality, 1);
}

#[test]
fn an_unresolved_angle_gives_exactly_the_two_mic_message() {
    let w = MeasuredWall { distance_m: 0.62, azimuth_rad: f32::NAN, elevation_rad: f32::NAN };
    for policy in [OrientationPolicy::default(), OrientationPolicy::Configured] {
        let got = oriented_distance_sensor(&config(), 9, &w, 70, 1e-4, true, policy);
        let want = distance_sensor_from_estimate(&config(), 9, 0.62, 70, 1e-4, true);
        assert_eq!(got, want);
    }
}

#[test]
fn no_detection_is_out_of_range_high_with_the_direction_kept() {
    let d = oriented_distance_sensor(
        &config(),
        0,
        &wall(1.0, 30.0, 0.0),
        10,
        1e-4,
        false,
        OrientationPolicy::default(),
    );
    assert_eq!((d.current_distance, d.signal_quality), (d.max_distance + 1, 1));
    assert_eq!(d.orientation, O::MAV_SENSOR_ROTATION_CUSTOM);
}

#[test]
fn nearest_standard_is_the_smallest_angle_of_the_ten_axes() {
    let (o, off) = nearest_standard([0.0, 0.0, 1.0]);
    assert_eq!((o, off), (O::MAV_SENSOR_ROTATION_PITCH_270, 0.0));
    let (o, off) = nearest_standard(propsonar_dialect::orientation::direction_from_angles(
        200f32.to_radians(),
        0.0,
    ));
    assert_eq!(o, O::MAV_SENSOR_ROTATION_YAW_180);
    assert!((off.to_degrees() - 20.0).abs() < 1e-3, "{off}");
}

#[test]
fn propsonar_range_carries_the_direction_and_both_round_trip() {
    let cfg = config();
    let estimate = RangeEstimate {
        distance_m: 0.7312,
        delay_s: 0.004,
        quality: 77,
        variance_m2: 1e-4,
        detected: true,
        mic_count: 4,
    };
    let direction = RangeDirection {
        azimuth_rad: 0.3,
        elevation_rad: -0.1,
        angle_std_rad: 0.05,
        orientation: O::MAV_SENSOR_ROTATION_CUSTOM,
    };
    let r = propsonar_range_with_direction(&cfg, 5, &estimate, &direction);
    assert_eq!((r.azimuth_rad, r.elevation_rad, r.angle_std_rad), (0.3, -0.1, 0.05));
    assert_eq!(
        (r.orientation, r.mic_count, r.distance_m),
        (O::MAV_SENSOR_ROTATION_CUSTOM, 4, 0.7312)
    );
    let none = propsonar_range_with_direction(
        &cfg,
        5,
        &RangeEstimate { detected: false, ..estimate },
        &direction,
    );
    assert!(none.azimuth_rad.is_nan() && none.elevation_rad.is_nan() && none.distance_m.is_nan());

    let ds = oriented_distance_sensor(
        &cfg,
        5,
        &wall(0.7312, 17.2, -5.7),
        77,
        1e-4,
        true,
        OrientationPolicy::default(),
    );
    let header = MavHeader { system_id: 1, component_id: 158, sequence: 3 };
    let mut decoder = Decoder::new();
    assert_eq!(ds.orientation, O::MAV_SENSOR_ROTATION_CUSTOM);
    for message in [MavMessage::DISTANCE_SENSOR(ds), MavMessage::PROPSONAR_RANGE(r)] {
        let mut buf: FrameBuf = [0; 280];
        let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("encodes");
        let frame = decoder.feed(&buf[..len]).next().expect("one frame").expect("valid");
        assert_eq!(frame.message, message);
    }
}
