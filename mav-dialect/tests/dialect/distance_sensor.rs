//! DISTANCE_SENSOR from an estimate: rounding, clamping, out-of-range-high for no detection,
//! quality and variance mapping, type and orientation.

use propsonar_dialect::distance_sensor::{
    covariance_from_variance, signal_quality_from_quality, COVARIANCE_UNKNOWN,
};
use propsonar_dialect::propsonar::{MavDistanceSensor, MavSensorOrientation};
use propsonar_dialect::{distance_sensor_from_estimate, DistanceSensorConfig};

fn config() -> DistanceSensorConfig {
    DistanceSensorConfig { min_distance_m: 0.2, max_distance_m: 3.0, ..Default::default() }
}

#[test]
fn defaults_are_forward_ultrasound_5_to_200_cm() {
    let d = distance_sensor_from_estimate(&DistanceSensorConfig::default(), 42, 1.0, 50, 0.0, true);
    assert_eq!(d.mavtype, MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND);
    assert_eq!(d.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_NONE);
    assert_eq!((d.min_distance, d.max_distance, d.current_distance), (5, 200, 100));
    assert_eq!((d.time_boot_ms, d.id, d.quaternion), (42, 0, [0.0; 4]));
}

#[test]
fn distances_round_to_the_nearest_cm() {
    for (m, cm) in [(0.6234, 62), (0.625, 63), (0.6349, 63), (1.005, 101), (2.999, 300)] {
        let d = distance_sensor_from_estimate(&config(), 0, m, 80, 0.0, true);
        assert_eq!(d.current_distance, cm, "{m} m");
    }
}

#[test]
fn readings_below_min_clamp_to_min_and_beyond_max_are_out_of_range() {
    let below = distance_sensor_from_estimate(&config(), 0, 0.05, 80, 1e-4, true);
    assert_eq!(below.current_distance, 20);
    assert_eq!(below.signal_quality, 80);
    let negative = distance_sensor_from_estimate(&config(), 0, -1.0, 80, 1e-4, true);
    assert_eq!(negative.current_distance, 20);
    let beyond = distance_sensor_from_estimate(&config(), 0, 3.2, 80, 1e-4, true);
    assert_eq!(beyond.current_distance, 301, "max + 1: ArduPilot OutOfRangeHigh");
    assert_eq!(beyond.signal_quality, 1);
    let at_max = distance_sensor_from_estimate(&config(), 0, 3.0, 80, 1e-4, true);
    assert_eq!(at_max.current_distance, 300);
}

#[test]
fn no_detection_is_max_plus_one_with_invalid_quality_and_unknown_covariance() {
    for (distance, detected) in [(1.0, false), (f32::NAN, true), (f32::INFINITY, true)] {
        let d = distance_sensor_from_estimate(&config(), 7, distance, 90, 1e-4, detected);
        assert_eq!(d.current_distance, 301, "{distance} {detected}");
        assert_eq!(d.signal_quality, 1);
        assert_eq!(d.covariance, COVARIANCE_UNKNOWN);
        assert_eq!((d.min_distance, d.max_distance), (20, 300));
    }
}

#[test]
fn quality_maps_to_signal_quality_1_to_100() {
    assert_eq!(signal_quality_from_quality(0), 1, "0 quality = invalid signal, never 'unknown'");
    assert_eq!(signal_quality_from_quality(1), 1);
    assert_eq!(signal_quality_from_quality(57), 57);
    assert_eq!(signal_quality_from_quality(100), 100);
    assert_eq!(signal_quality_from_quality(250), 100);
    for q in 0..=255u8 {
        let s = signal_quality_from_quality(q);
        assert!((1..=100).contains(&s));
    }
}

#[test]
fn variance_maps_to_covariance_in_cm2() {
    assert_eq!(covariance_from_variance(0.0), 0);
    assert_eq!(covariance_from_variance(1.0e-4), 1, "1 cm std = 1 cm^2");
    assert_eq!(covariance_from_variance(3.6e-3), 36, "6 cm std");
    assert_eq!(covariance_from_variance(1.26e-4), 1);
    assert_eq!(covariance_from_variance(1.5e-4), 2, "rounded half up");
    assert_eq!(covariance_from_variance(0.0254), 254);
    assert_eq!(covariance_from_variance(1.0), 254, "clamped below the 'unknown' value");
    assert_eq!(covariance_from_variance(-1.0), 255);
    assert_eq!(covariance_from_variance(f32::NAN), 255);
    assert_eq!(covariance_from_variance(f32::INFINITY), 255);
}

#[test]
fn orientation_id_and_fov_come_from_the_config() {
    let right = DistanceSensorConfig {
        orientation: DistanceSensorConfig::ORIENTATION_RIGHT,
        id: 4,
        horizontal_fov_rad: 0.7,
        vertical_fov_rad: 0.3,
        ..config()
    };
    let d = distance_sensor_from_estimate(&right, 0, 1.0, 50, 0.0, true);
    assert_eq!(d.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90);
    assert_eq!(DistanceSensorConfig::ORIENTATION_LEFT as u32, 6, "YAW_270 = left");
    assert_eq!((d.id, d.horizontal_fov, d.vertical_fov), (4, 0.7, 0.3));
}

#[test]
fn limits_are_consistent_even_for_odd_configs() {
    let swapped = DistanceSensorConfig { min_distance_m: 5.0, max_distance_m: 1.0, ..config() };
    assert_eq!(swapped.limits_cm(), (100, 100));
    let huge = DistanceSensorConfig { max_distance_m: 1.0e6, ..config() };
    assert_eq!(huge.limits_cm().1, u16::MAX - 1, "max + 1 must still fit u16");
    let d = distance_sensor_from_estimate(&huge, 0, 1.0, 50, 0.0, false);
    assert_eq!(d.current_distance, u16::MAX);
}
