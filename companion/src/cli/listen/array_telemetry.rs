//! What a microphone array's sensor sends per estimate (the M-mic counterpart of
//! `telemetry::SensorTelemetry`): PROPSONAR_RANGE with the wall normal's azimuth, elevation and
//! their uncertainty, DISTANCE_SENSOR with the measured orientation (mav-dialect `orientation`:
//! the nearest standard rotation or ROTATION_CUSTOM with the quaternion), OBSTACLE_DISTANCE
//! sectors of the wall plane over the array's fan, and HEARTBEAT at 1 Hz. Sans-IO: times are the
//! audio's, frames go to a callback. `listen` does not run it yet (the array estimator runs
//! below real time: docs/results/bench-estimate.md).

use propsonar_dialect::propsonar::MavState;
use propsonar_dialect::{
    obstacle_distance_from_wall, oriented_distance_sensor, propsonar_range_with_direction,
    sensor_heartbeat, DistanceSensorConfig, FrameBuf, FrameWriter, MavMessage, MeasuredWall,
    OrientationPolicy, RangeDirection, RangeEstimate, SectorLayout, MAX_FRAME_LEN,
};

use crate::cli::pipeline::TimedEstimate;

/// HEARTBEAT period (s of audio).
const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// OBSTACLE_DISTANCE sector width (deg).
const SECTOR_DEG: f32 = 5.0;

/// The array sensor's MAVLink output, scheduled on audio time.
#[derive(Debug)]
pub struct ArrayTelemetry {
    writer: FrameWriter,
    distance: DistanceSensorConfig,
    sectors: SectorLayout,
    policy: OrientationPolicy,
    mic_count: u8,
    next_heartbeat_s: f64,
}

impl ArrayTelemetry {
    /// Frames sent as (`sysid`, `compid`); OBSTACLE_DISTANCE covers +-`fan_azimuth_deg` (the
    /// estimator's fan) in 5-degree sectors.
    pub fn new(
        distance: DistanceSensorConfig,
        sysid: u8,
        compid: u8,
        fan_azimuth_deg: f32,
        policy: OrientationPolicy,
        mic_count: u8,
    ) -> Self {
        Self {
            writer: FrameWriter::new(sysid, compid),
            distance,
            sectors: SectorLayout::centred(fan_azimuth_deg, SECTOR_DEG),
            policy,
            mic_count,
            next_heartbeat_s: 0.0,
        }
    }

    fn emit(&mut self, message: &MavMessage, out: &mut impl FnMut(&[u8])) {
        let mut buf: FrameBuf = [0; MAX_FRAME_LEN];
        if let Ok(frame) = self.writer.write(message, &mut buf) {
            out(frame);
        }
    }

    /// One array estimate: PROPSONAR_RANGE, DISTANCE_SENSOR and OBSTACLE_DISTANCE, then a
    /// HEARTBEAT when one is due, each as one frame to `out`. An estimate without angles (a
    /// pair) is sent like the two-mic sensor's, with OBSTACLE_DISTANCE left out.
    pub fn on_estimate(&mut self, e: &TimedEstimate, mut out: impl FnMut(&[u8])) {
        let est = &e.estimate;
        let time_boot_ms = (e.time_s * 1000.0).min(f64::from(u32::MAX)) as u32;
        let time_usec = (e.time_s.max(0.0) * 1e6) as u64;
        let (azimuth_rad, elevation_rad, angle_std_rad) = match e.angles {
            Some(a) => (
                a.azimuth_rad,
                a.elevation_rad,
                (a.azimuth_var_rad2.max(0.0) + a.elevation_var_rad2.max(0.0)).sqrt(),
            ),
            None => (f32::NAN, f32::NAN, f32::NAN),
        };
        let wall = MeasuredWall { distance_m: est.distance_m, azimuth_rad, elevation_rad };
        let reading = oriented_distance_sensor(
            &self.distance,
            time_boot_ms,
            &wall,
            est.quality,
            est.variance_m2,
            est.detected,
            self.policy,
        );
        let full = RangeEstimate::new(
            (est.distance_m, est.delay_s, est.quality, est.variance_m2, est.detected),
            self.mic_count,
        );
        let direction = RangeDirection {
            azimuth_rad,
            elevation_rad,
            angle_std_rad,
            orientation: reading.orientation,
        };
        let range = propsonar_range_with_direction(&self.distance, time_usec, &full, &direction);
        self.emit(&MavMessage::PROPSONAR_RANGE(range), &mut out);
        self.emit(&MavMessage::DISTANCE_SENSOR(reading), &mut out);
        if e.angles.is_some() {
            let seen = est.detected.then_some(&wall);
            let sectors =
                obstacle_distance_from_wall(&self.distance, &self.sectors, time_usec, seen);
            self.emit(&MavMessage::OBSTACLE_DISTANCE(sectors), &mut out);
        }
        if e.time_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = e.time_s + HEARTBEAT_PERIOD_S;
            self.emit(
                &MavMessage::HEARTBEAT(sensor_heartbeat(MavState::MAV_STATE_ACTIVE)),
                &mut out,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::array::ArrayPipeline;
    use propsonar_dialect::propsonar::MavSensorOrientation;
    use propsonar_dialect::Decoder;
    use propsonar_dsp::array::ArrayConfig;
    use propsonar_eval::array::run::{render, ArrayScene};

    const AZIMUTH_DEG: f64 = 22.5;
    const DISTANCE_M: f64 = 0.3;

    /// A fixed-seed 4-mic scene (the square, recorded props, 20 dB, the wall 0.3 m away turned
    /// 22.5 deg right) through the array pipeline and the telemetry: the frames carry the
    /// scene's angle within the estimator's accuracy there (0.95 deg RMS in
    /// docs/results/array-sweep.csv; 3 deg asserted).
    #[test]
    fn the_frames_of_a_turned_wall_carry_its_angle() {
        let spec = ArrayScene::turned("square", DISTANCE_M, AZIMUTH_DEG, 2.5, 16);
        let (audio, geometry) = render(&spec).expect("renders");
        let config = ArrayConfig::default();
        let mut pipeline = ArrayPipeline::new(config, &geometry).expect("pipeline");
        let mut telemetry = ArrayTelemetry::new(
            DistanceSensorConfig { max_distance_m: 2.0, ..DistanceSensorConfig::default() },
            1,
            158,
            config.fan_azimuth_deg,
            OrientationPolicy::default(),
            4,
        );
        let mut bytes = Vec::new();
        let mut estimates = 0;
        pipeline.push(&audio, |e| {
            if e.time_s > 1.0 {
                estimates += 1;
                telemetry.on_estimate(e, |f| bytes.extend_from_slice(f));
            }
        });
        assert!(estimates > 30, "{estimates}");
        let mut decoder: Decoder<MavMessage> = Decoder::new();
        let (mut ranges, mut readings, mut sectors, mut heartbeats) = (0, 0, 0, 0);
        let near = |deg: f64| (deg - AZIMUTH_DEG).abs() < 3.0;
        let (mut range_ok, mut reading_ok, mut sector_ok) = (0, 0, 0);
        for m in decoder.feed(&bytes).flatten() {
            match m.message {
                MavMessage::PROPSONAR_RANGE(r) => {
                    ranges += 1;
                    assert_eq!(r.mic_count, 4);
                    assert!(r.angle_std_rad.is_finite() && r.angle_std_rad > 0.0);
                    if near(f64::from(r.azimuth_rad).to_degrees())
                        && (f64::from(r.distance_m) - DISTANCE_M).abs() < 0.02
                    {
                        range_ok += 1;
                    }
                }
                MavMessage::DISTANCE_SENSOR(d) => {
                    readings += 1;
                    // 22.5 deg is beyond the 10 deg threshold: CUSTOM, yaw in the quaternion.
                    assert_eq!(d.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_CUSTOM);
                    let [w, x, y, z] = d.quaternion.map(f64::from);
                    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
                    if near(yaw.to_degrees()) && d.current_distance.abs_diff(30) <= 2 {
                        reading_ok += 1;
                    }
                }
                MavMessage::OBSTACLE_DISTANCE(o) => {
                    sectors += 1;
                    // Centre of the nearest sectors (at 0.3 m several round to the same cm).
                    let nearest = o.distances.iter().min().copied().unwrap_or(u16::MAX);
                    let angles: Vec<f64> = (0..o.distances.len())
                        .filter(|&j| o.distances[j] == nearest)
                        .map(|j| f64::from(o.angle_offset + j as f32 * o.increment_f))
                        .collect();
                    let angle = angles.iter().sum::<f64>() / angles.len() as f64;
                    if (angle - AZIMUTH_DEG).abs() <= 5.0 {
                        sector_ok += 1;
                    }
                }
                MavMessage::HEARTBEAT(_) => heartbeats += 1,
                other => panic!("unexpected {other:?}"),
            }
        }
        assert_eq!((ranges, readings, sectors), (estimates, estimates, estimates));
        assert_eq!(heartbeats, 2, "1 Hz over 1.5 s of estimates");
        for (what, ok) in [("range", range_ok), ("reading", reading_ok), ("sectors", sector_ok)] {
            assert!(ok * 10 >= estimates * 8, "{what}: {ok} of {estimates} carry the angle");
        }
    }
}
