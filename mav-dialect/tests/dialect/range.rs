//! PROPSONAR_RANGE from an estimate: the distance at full resolution (not centimetres), its
//! standard deviation, NaN and no reflector for no detection, and an encode/decode round trip.

use propsonar_dialect::propsonar::{MavSensorOrientation, PROPSONAR_RANGE_DATA};
use propsonar_dialect::{
    encode, propsonar_range_from_estimate, Decoder, DistanceSensorConfig, FrameBuf, MavHeader,
    MavMessage, MavlinkVersion, RangeEstimate,
};

fn estimate(distance_m: f32, detected: bool) -> RangeEstimate {
    RangeEstimate {
        distance_m,
        delay_s: 2.0 * distance_m / 343.0,
        quality: 87,
        variance_m2: 4.0e-6,
        detected,
        mic_count: 2,
    }
}

fn config() -> DistanceSensorConfig {
    DistanceSensorConfig {
        max_distance_m: 2.0,
        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90,
        ..Default::default()
    }
}

#[test]
fn the_distance_keeps_its_millimetres() {
    let r = propsonar_range_from_estimate(&config(), 1_234_567, &estimate(0.1234, true));
    assert_eq!(r.distance_m, 0.1234, "not rounded to centimetres");
    assert!((r.distance_std_m - 0.002).abs() < 1e-6, "{}", r.distance_std_m);
    assert_eq!(
        (r.time_usec, r.quality, r.reflector, r.reflector_count, r.mic_count),
        (1_234_567, 87, 0, 1, 2)
    );
    assert_eq!(r.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90);
    assert!(r.azimuth_rad.is_nan() && r.elevation_rad.is_nan() && r.angle_std_rad.is_nan());
}

#[test]
fn no_detection_beyond_range_or_nan_is_no_reflector() {
    for e in [estimate(0.5, false), estimate(2.5, true), estimate(f32::NAN, true)] {
        let r = propsonar_range_from_estimate(&config(), 0, &e);
        assert!(r.distance_m.is_nan() && r.distance_std_m.is_nan(), "{e:?}");
        assert_eq!((r.reflector_count, r.quality), (0, 0), "{e:?}");
    }
    let unknown = RangeEstimate { variance_m2: f32::NAN, ..estimate(0.5, true) };
    let r = propsonar_range_from_estimate(&config(), 0, &unknown);
    assert_eq!(r.distance_m, 0.5);
    assert!(r.distance_std_m.is_nan());
}

#[test]
fn round_trips_through_a_frame() {
    let r = propsonar_range_from_estimate(&config(), 42, &estimate(0.3071, true));
    let header = MavHeader { system_id: 1, component_id: 158, sequence: 3 };
    let mut buf: FrameBuf = [0; 280];
    let len = encode(MavlinkVersion::V2, header, &MavMessage::PROPSONAR_RANGE(r.clone()), &mut buf)
        .expect("encodes");
    let mut decoder = Decoder::new();
    let frame = decoder.feed(&buf[..len]).next().expect("a frame").expect("valid");
    let MavMessage::PROPSONAR_RANGE(back) = frame.message else { panic!("{:?}", frame.message) };
    let same = |a: f32, b: f32| a == b || (a.is_nan() && b.is_nan());
    let PROPSONAR_RANGE_DATA { distance_m, distance_std_m, azimuth_rad, .. } = back.clone();
    assert!(same(distance_m, r.distance_m) && same(distance_std_m, r.distance_std_m));
    assert!(azimuth_rad.is_nan());
    assert_eq!((back.time_usec, back.quality, back.mic_count), (42, 87, 2));
}
