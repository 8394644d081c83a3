//! What the sensor streams on its own: HEARTBEAT 1 Hz, PROPSONAR_RANGE and DISTANCE_SENSOR per
//! estimate, status 1 Hz,
//! the delay series, the same frames on both ports, from the vehicle's sysid.

use propsonar_dialect::propsonar::{
    MavAutopilot, MavDistanceSensor, MavSensorOrientation, MavState, MavType, PropsonarStatusFlags,
};
use propsonar_firmware::Port;

use crate::only;
use crate::support::{Bench, Scene, FS, SENSOR};

#[test]
fn distance_sensor_at_the_estimate_rate_with_the_wall_distance() {
    let mut b = Bench::after_playing(Scene::render(3.0, Some(0.8), 0.02, 11));
    let msgs = b.take(Port::Telem);
    let ds = only!(msgs, DISTANCE_SENSOR);
    // One per 2048-sample frame: 3 s x 44116.875 / 2048 = 64.6 -> 64 frames.
    let frames = (3.0 * f64::from(FS)) as usize / 1024 * 1024 / 2048;
    assert_eq!(ds.len(), frames, "one DISTANCE_SENSOR per estimate");
    let rate = ds.len() as f64 / 3.0;
    assert!(rate >= 20.0, "estimate rate {rate:.1} Hz below the 20 Hz default");
    for (h, d) in &ds {
        assert_eq!((h.system_id as u8, h.component_id), SENSOR);
        assert_eq!(d.mavtype, MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND);
        assert_eq!(d.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_NONE);
        assert_eq!((d.min_distance, d.max_distance), (5, 200));
    }
    // time_boot_ms increases by one frame period (46.4 ms) per message.
    for w in ds.windows(2) {
        let dt = w[1].1.time_boot_ms - w[0].1.time_boot_ms;
        assert!((45..=48).contains(&dt), "{dt} ms between estimates");
    }
    // After the CSD average settles, the wall at 0.8 m is found within 2 cm.
    let settled = &ds[16..];
    let good = settled
        .iter()
        .filter(|(_, d)| d.signal_quality > 1 && (d.current_distance as i32 - 80).abs() <= 2)
        .count();
    assert!(
        good * 10 >= settled.len() * 9,
        "only {good} of {} settled readings at 80 +- 2 cm: {:?}",
        settled.len(),
        settled.iter().map(|(_, d)| d.current_distance).collect::<Vec<_>>()
    );
}

/// Every estimate goes out twice: PROPSONAR_RANGE at full resolution, then DISTANCE_SENSOR in
/// centimetres; the two agree to the rounding, and the float one is not rounded.
#[test]
fn propsonar_range_beside_every_distance_sensor_at_full_resolution() {
    let mut b = Bench::after_playing(Scene::render(3.0, Some(0.8), 0.02, 11));
    let msgs = b.take(Port::Telem);
    let ds = only!(msgs, DISTANCE_SENSOR);
    let full = only!(msgs, PROPSONAR_RANGE);
    assert_eq!(full.len(), ds.len(), "one PROPSONAR_RANGE per DISTANCE_SENSOR");
    // each PROPSONAR_RANGE comes just before its DISTANCE_SENSOR
    let kinds: Vec<bool> = msgs
        .iter()
        .filter_map(|(_, m)| match m {
            propsonar_dialect::propsonar::MavMessage::PROPSONAR_RANGE(_) => Some(true),
            propsonar_dialect::propsonar::MavMessage::DISTANCE_SENSOR(_) => Some(false),
            _ => None,
        })
        .collect();
    assert!(kinds.chunks(2).all(|c| c == [true, false]), "{kinds:?}");
    let mut off_grid = 0;
    for ((h, r), (_, d)) in full.iter().zip(&ds) {
        assert_eq!((h.system_id as u8, h.component_id), SENSOR);
        assert_eq!(r.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_NONE);
        assert_eq!((r.reflector, r.mic_count), (0, 2));
        assert_eq!(u64::from(d.time_boot_ms), r.time_usec / 1000);
        if d.signal_quality > 1 {
            assert_eq!(r.reflector_count, 1);
            let cm = (r.distance_m * 100.0).round() as u16;
            assert_eq!(cm.max(d.min_distance), d.current_distance, "{} m", r.distance_m);
            off_grid += usize::from((r.distance_m * 100.0 - f32::from(cm)).abs() > 1e-3);
        }
    }
    assert!(off_grid * 2 > full.len(), "the float distances are not whole centimetres");
}

#[test]
fn heartbeat_and_status_once_per_second_and_both_ports_identical() {
    let mut b = Bench::after_playing(Scene::render(3.2, Some(1.0), 0.02, 12));
    let telem = b.take_bytes(Port::Telem);
    let usb = b.take_bytes(Port::Usb);
    assert!(!telem.is_empty());
    assert_eq!(telem, usb, "both ports carry the same stream");
    let mut b2 = Bench::after_playing(Scene::render(3.2, Some(1.0), 0.02, 12));
    let msgs = b2.take(Port::Usb);
    let hb = only!(msgs, HEARTBEAT);
    // At t = 0 (first poll), 1, 2, 3 s.
    assert_eq!(hb.len(), 4, "HEARTBEAT at 1 Hz over 3.2 s");
    for (h, m) in &hb {
        assert_eq!((h.system_id as u8, h.component_id), SENSOR);
        assert_eq!(
            (m.mavtype, m.autopilot),
            (MavType::MAV_TYPE_GENERIC, MavAutopilot::MAV_AUTOPILOT_INVALID)
        );
    }
    assert_eq!(hb.last().map(|(_, m)| m.system_status), Some(MavState::MAV_STATE_ACTIVE));
    let st = only!(msgs, PROPSONAR_STATUS);
    assert_eq!(st.len(), 4, "PROPSONAR_STATUS at 1 Hz");
    let last = &st.last().expect("status").1;
    assert_eq!(last.frame_len, 2048);
    assert_eq!(last.sample_rate_hz, 44_117);
    assert!(
        (last.estimate_rate_hz - FS / 2048.0).abs() < 1.5,
        "estimate rate {}",
        last.estimate_rate_hz
    );
    assert!(last.flags.contains(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DELAY_SERIES));
    assert!(
        last.mic_level_dbfs.iter().all(|&l| l < -20.0 && l > -60.0),
        "{:?}",
        last.mic_level_dbfs
    );
    // MAVLink 2 sequence numbers count every frame of the component.
    let mut b3 = Bench::after_playing(Scene::render(1.0, None, 0.02, 13));
    let seqs: Vec<u8> = b3.take(Port::Telem).iter().map(|(h, _)| h.sequence).collect();
    for w in seqs.windows(2) {
        assert_eq!(w[1], w[0].wrapping_add(1));
    }
}

#[test]
fn delay_series_streams_at_its_rate_and_covers_the_distance_range() {
    let mut b = Bench::after_playing(Scene::render(2.0, Some(0.5), 0.02, 14));
    let series = only!(b.take(Port::Telem), PROPSONAR_DELAY_SERIES);
    // PSN_DS_RATE default 5 Hz, PSN_DS_LEN 128 elements at most = one message per series.
    assert!((9..=11).contains(&series.len()), "{} series messages in 2 s", series.len());
    for (_, s) in &series {
        assert!(s.total_len <= 128 && s.total_len >= 64, "{} elements", s.total_len);
        assert_eq!((s.offset, u16::from(s.count)), (0, s.total_len));
        assert!(s.value_max > s.value_min);
        assert_eq!(s.sample_rate_hz, 44_117);
    }
    let seq: Vec<u16> = series.iter().map(|(_, s)| s.sequence).collect();
    assert_eq!(seq, (0..series.len() as u16).collect::<Vec<_>>());
    // The brightest element of the last series is the echo of the wall at 0.5 m.
    let (_, last) = series.last().expect("a series");
    let peak = (0..128).max_by_key(|&j| last.data[j]).expect("non-empty");
    let lag = f32::from(last.first_lag) + (peak as f32 + 0.5) * f32::from(last.lag_step);
    let g = propsonar_dsp::Geometry::paper_vehicle();
    let expected = g.echo_delay_s(0.5) * FS;
    assert!(
        (lag - expected).abs() <= f32::from(last.lag_step) + 1.0,
        "peak at lag {lag}, echo at {expected}"
    );
}
