//! OBSTACLE_DISTANCE from a wall plane: every covered sector against a bisection along its ray
//! (no d / cos formula), "no obstacle" (max + 1) where the ray misses or the range is beyond
//! max, UINT16_MAX outside the fan, the frame and increment fields as ArduPilot and PX4 read
//! them, the sector layout helpers, and an encode/decode round trip.

use propsonar_dialect::obstacle_distance::{DISTANCE_UNKNOWN, SECTORS};
use propsonar_dialect::propsonar::{MavDistanceSensor, MavFrame};
use propsonar_dialect::{
    encode, obstacle_distance_from_wall, Decoder, DistanceSensorConfig, FrameBuf, MavHeader,
    MavMessage, MavlinkVersion, MeasuredWall, SectorLayout,
};

fn config() -> DistanceSensorConfig {
    DistanceSensorConfig { min_distance_m: 0.05, max_distance_m: 2.5, ..Default::default() }
}

/// Range along the horizontal direction at `sector_deg` to the plane with normal (az, el) at d,
/// by bisection over 0..100 m; None when the ray does not cross it.
fn reference_range(d: f64, az_deg: f64, el_deg: f64, sector_deg: f64) -> Option<f64> {
    let (a, e, s) = (az_deg.to_radians(), el_deg.to_radians(), sector_deg.to_radians());
    let n = [e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()];
    let side = |t: f64| n[0] * t * s.cos() + n[1] * t * s.sin() - d;
    crate::reference::ray_crossing(side)
}

#[test]
fn every_covered_sector_is_the_planes_range_along_it() {
    let layout = SectorLayout::default();
    for (d, az, el) in
        [(0.5f64, 0.0f64, 0.0f64), (0.8, 30.0, 0.0), (0.3, -45.0, 10.0), (1.5, 60.0, -20.0)]
    {
        let wall = MeasuredWall {
            distance_m: d as f32,
            azimuth_rad: (az as f32).to_radians(),
            elevation_rad: (el as f32).to_radians(),
        };
        let m = obstacle_distance_from_wall(&config(), &layout, 99, Some(&wall));
        for j in 0..SECTORS {
            let got = m.distances[j];
            if j >= layout.covered {
                assert_eq!(got, DISTANCE_UNKNOWN, "sector {j} is outside the fan");
                continue;
            }
            let sector = f64::from(layout.sector_deg(j));
            // The ray more than 85 deg off the normal is "not hit" by design.
            let off = {
                let (a, e, s) = (az.to_radians(), el.to_radians(), sector.to_radians());
                (e.cos() * (s - a).cos()).acos().to_degrees()
            };
            let want = match reference_range(d, az, el, sector) {
                Some(r) if off < 85.0 && r * 100.0 <= 250.0 => ((r * 100.0).round() as u16).max(5),
                _ => 251,
            };
            assert_eq!(got, want, "wall d {d} az {az} el {el}, sector {j} at {sector} deg");
        }
        let nearest = m.distances[..layout.covered].iter().min().copied().unwrap_or(0);
        let normal_cm = (d * 100.0 / el.to_radians().cos()).round() as u16;
        assert!(
            nearest <= normal_cm + 1,
            "the sector nearest the normal: {nearest} vs {normal_cm}"
        );
    }
}

#[test]
fn the_fields_are_what_ardupilot_and_px4_read() {
    let m = obstacle_distance_from_wall(&config(), &SectorLayout::default(), 123_456, None);
    assert_eq!(m.frame, MavFrame::MAV_FRAME_BODY_FRD);
    assert_eq!(m.sensor_type, MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND);
    assert_eq!((m.increment, m.increment_f, m.angle_offset), (0, 5.0, -60.0));
    assert_eq!((m.min_distance, m.max_distance, m.time_usec), (5, 250, 123_456));
    // ArduPilot reads min(360 / increment + 0.5, 72) elements: all 72.
    assert_eq!(((360.0 / m.increment_f + 0.5) as usize).min(SECTORS), SECTORS);
    // No wall detected: no obstacle in the fan, unknown outside it.
    assert!(m.distances[..25].iter().all(|&v| v == 251));
    assert!(m.distances[25..].iter().all(|&v| v == DISTANCE_UNKNOWN));
}

#[test]
fn a_wall_beyond_max_or_a_non_finite_one_is_no_obstacle() {
    let layout = SectorLayout::default();
    let far = MeasuredWall { distance_m: 3.0, azimuth_rad: 0.0, elevation_rad: 0.0 };
    let nan = MeasuredWall { distance_m: f32::NAN, azimuth_rad: 0.0, elevation_rad: 0.0 };
    for wall in [far, nan] {
        let m = obstacle_distance_from_wall(&config(), &layout, 0, Some(&wall));
        assert!(m.distances[..25].iter().all(|&v| v == 251), "{wall:?}: {:?}", &m.distances[..25]);
    }
    // Closer than min is clamped up to min, like DISTANCE_SENSOR.
    let near = MeasuredWall { distance_m: 0.02, azimuth_rad: 0.0, elevation_rad: 0.0 };
    let m = obstacle_distance_from_wall(&config(), &layout, 0, Some(&near));
    assert_eq!(m.distances[12], 5);
}

#[test]
fn centred_layouts_cover_the_half_width() {
    let l = SectorLayout::centred(60.0, 5.0);
    assert_eq!(l, SectorLayout::FAN_60);
    assert_eq!((l.sector_deg(0), l.sector_deg(12), l.sector_deg(24)), (-60.0, 0.0, 60.0));
    let l = SectorLayout::centred(180.0, 5.0);
    assert_eq!(l.covered, SECTORS);
    assert_eq!(l.sector_deg(0), -175.0);
    assert_eq!(SectorLayout::centred(0.0, 5.0).covered, 1);
}

#[test]
fn it_round_trips_through_the_encoder_and_decoder() {
    let wall = MeasuredWall { distance_m: 0.74, azimuth_rad: 0.4, elevation_rad: 0.0 };
    let m = obstacle_distance_from_wall(&config(), &SectorLayout::default(), 42, Some(&wall));
    let message = MavMessage::OBSTACLE_DISTANCE(m);
    let header = MavHeader { system_id: 1, component_id: 158, sequence: 0 };
    let mut buf: FrameBuf = [0; 280];
    let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("encodes");
    let frame = Decoder::new().feed(&buf[..len]).next().expect("one frame").expect("valid");
    assert_eq!(frame.message, message);
}
