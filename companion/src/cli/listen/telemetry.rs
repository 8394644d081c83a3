//! What `propsonar listen` sends on its MAVLink links, the way the firmware does (firmware/src/app.rs):
//! PROPSONAR_RANGE (full resolution) and DISTANCE_SENSOR for every estimate, HEARTBEAT and PROPSONAR_STATUS at 1 Hz, the delay series
//! (PROPSONAR_DELAY_SERIES) at its own rate. Sans-IO: times are the audio's, frames go to a callback.

use propsonar_dialect::delay_series::{DelaySeriesLayout, DelaySeriesSlices};
use propsonar_dialect::propsonar::{
    MavState, PropsonarExtraction, PropsonarMethod, PropsonarStatusFlags, PROPSONAR_STATUS_DATA,
};
use propsonar_dialect::{
    distance_sensor_from_estimate, propsonar_range_from_estimate, sensor_heartbeat,
    DistanceSensorConfig, FrameBuf, FrameWriter, MavMessage, RangeEstimate, MAX_FRAME_LEN,
};
use propsonar_dsp::{Estimate, Estimator, Extraction, Method, RustFft};

/// HEARTBEAT and PROPSONAR_STATUS period (s of audio).
const STATUS_PERIOD_S: f64 = 1.0;
/// Elements of a transmitted delay series (the firmware's PSN_DS_LEN default).
const SERIES_ELEMENTS: usize = 128;

/// Microphones `listen` estimates from (a stereo input: front and rear).
const MIC_COUNT: u8 = 2;

/// Input health the status message reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InputHealth {
    /// RMS level per mic over the last block, dBFS.
    pub level_dbfs: [f32; 2],
    /// Dropouts (stalls, overruns, stream errors) since the start (PROPSONAR_STATUS.dma_overruns).
    pub dropouts: u32,
}

/// The sensor's MAVLink output, scheduled on audio time.
#[derive(Debug)]
pub struct SensorTelemetry {
    writer: FrameWriter,
    distance: DistanceSensorConfig,
    layout: DelaySeriesLayout,
    sample_rate_hz: u32,
    series_period_s: Option<f64>,
    next_series_s: f64,
    next_status_s: f64,
    sequence: u16,
    estimates_since_status: u32,
    last_status_s: f64,
    estimate_rate_hz: f32,
}

impl SensorTelemetry {
    /// Telemetry of `estimator`'s estimates, sent as (`sysid`, `compid`); the delay series goes
    /// out `series_rate_hz` times a second (0: never) over the lags of the distance range.
    pub fn new(
        estimator: &Estimator<RustFft>,
        distance: DistanceSensorConfig,
        sysid: u8,
        compid: u8,
        series_rate_hz: f64,
    ) -> Self {
        let c = estimator.config();
        let g = estimator.geometry();
        let lag = |d: f32| f64::from(g.echo_delay_s(d) * c.sample_rate_hz);
        let len = estimator.delay_series().len().max(1);
        let min_lag = (lag(distance.min_distance_m).floor().max(0.0) as usize).min(len - 1);
        let max_lag = (lag(distance.max_distance_m).ceil() as usize + 1).clamp(min_lag + 1, len);
        Self {
            writer: FrameWriter::new(sysid, compid),
            distance,
            layout: DelaySeriesLayout::covering(min_lag, max_lag, SERIES_ELEMENTS),
            sample_rate_hz: c.sample_rate_hz.round() as u32,
            series_period_s: (series_rate_hz > 0.0).then(|| 1.0 / series_rate_hz),
            next_series_s: 0.0,
            next_status_s: 0.0,
            sequence: 0,
            estimates_since_status: 0,
            last_status_s: 0.0,
            estimate_rate_hz: 0.0,
        }
    }

    fn emit(&mut self, message: &MavMessage, out: &mut impl FnMut(&[u8])) {
        let mut buf: FrameBuf = [0; MAX_FRAME_LEN];
        if let Ok(frame) = self.writer.write(message, &mut buf) {
            out(frame);
        }
    }

    /// One estimate made at `time_s` of audio by `estimator`: its PROPSONAR_RANGE and
    /// DISTANCE_SENSOR, and whatever
    /// periodic message is due, each as one frame to `out`.
    pub fn on_estimate(
        &mut self,
        time_s: f64,
        est: &Estimate,
        estimator: &Estimator<RustFft>,
        health: InputHealth,
        mut out: impl FnMut(&[u8]),
    ) {
        let time_boot_ms = (time_s * 1000.0).min(f64::from(u32::MAX)) as u32;
        let full = RangeEstimate::new(
            (est.distance_m, est.delay_s, est.quality, est.variance_m2, est.detected),
            MIC_COUNT,
        );
        let time_usec = (time_s.max(0.0) * 1e6) as u64;
        let range = propsonar_range_from_estimate(&self.distance, time_usec, &full);
        self.emit(&MavMessage::PROPSONAR_RANGE(range), &mut out);
        let reading = distance_sensor_from_estimate(
            &self.distance,
            time_boot_ms,
            est.distance_m,
            est.quality,
            est.variance_m2,
            est.detected,
        );
        self.emit(&MavMessage::DISTANCE_SENSOR(reading), &mut out);
        self.estimates_since_status += 1;
        if time_s >= self.next_status_s {
            self.next_status_s = time_s + STATUS_PERIOD_S;
            self.emit(
                &MavMessage::HEARTBEAT(sensor_heartbeat(MavState::MAV_STATE_ACTIVE)),
                &mut out,
            );
            let status = self.status(time_s, time_boot_ms, est, estimator, health);
            self.emit(&MavMessage::PROPSONAR_STATUS(status), &mut out);
        }
        if let Some(period) = self.series_period_s.filter(|_| time_s >= self.next_series_s) {
            self.next_series_s = time_s + period;
            let slices = DelaySeriesSlices::new(
                self.layout,
                estimator.delay_series(),
                self.sequence,
                time_boot_ms,
                self.sample_rate_hz,
            );
            self.sequence = self.sequence.wrapping_add(1);
            for slice in slices {
                self.emit(&MavMessage::PROPSONAR_DELAY_SERIES(slice), &mut out);
            }
        }
    }

    fn status(
        &mut self,
        time_s: f64,
        time_boot_ms: u32,
        est: &Estimate,
        estimator: &Estimator<RustFft>,
        health: InputHealth,
    ) -> PROPSONAR_STATUS_DATA {
        let elapsed_s = time_s - self.last_status_s;
        if elapsed_s > 0.0 {
            self.estimate_rate_hz = (f64::from(self.estimates_since_status) / elapsed_s) as f32;
        }
        (self.estimates_since_status, self.last_status_s) = (0, time_s);
        let c = estimator.config();
        let mut flags = PropsonarStatusFlags::empty();
        flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DETECTED, est.detected);
        flags.set(
            PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DELAY_SERIES,
            self.series_period_s.is_some(),
        );
        let psr = estimator.last_peak_to_sidelobe();
        PROPSONAR_STATUS_DATA {
            uptime_ms: time_boot_ms,
            sample_rate_hz: self.sample_rate_hz,
            estimate_rate_hz: self.estimate_rate_hz,
            frame_len: u16::try_from(c.frame_len).unwrap_or(u16::MAX),
            method: if c.method == Method::Channel {
                PropsonarMethod::PROPSONAR_METHOD_CHANNEL
            } else {
                PropsonarMethod::PROPSONAR_METHOD_BEAM
            },
            extraction: if c.extraction == Extraction::Tracked {
                PropsonarExtraction::PROPSONAR_EXTRACTION_TRACKED
            } else {
                PropsonarExtraction::PROPSONAR_EXTRACTION_PAPER
            },
            flags,
            delay_s: est.delay_s,
            distance_m: est.distance_m,
            quality: est.quality,
            peak_sidelobe_db: if psr > 0.0 { 20.0 * psr.log10() } else { 0.0 },
            mic_level_dbfs: health.level_dbfs,
            clip_count: [0; 2],
            cpu_load: 0,
            dma_overruns: health.dropouts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_dialect::{Decoder, MavMessage};
    use propsonar_dsp::{EstimatorConfig, Geometry};

    #[test]
    fn every_estimate_is_a_propsonar_range_and_a_distance_sensor_and_the_periodic_messages_keep_their_rates(
    ) {
        let config = EstimatorConfig::default();
        let estimator =
            Estimator::<RustFft>::new(config, &Geometry::paper_vehicle()).expect("estimator");
        let mut telemetry =
            SensorTelemetry::new(&estimator, DistanceSensorConfig::default(), 1, 158, 5.0);
        let est = Estimate {
            distance_m: 0.4037,
            delay_s: 0.0024,
            quality: 80,
            variance_m2: 1e-4,
            detected: true,
        };
        let mut bytes = Vec::new();
        // 2 s of audio at 20 estimates/s
        for k in 0..40 {
            let t = f64::from(k) * 0.05;
            telemetry.on_estimate(t, &est, &estimator, InputHealth::default(), |f| {
                bytes.extend_from_slice(f)
            });
        }
        let mut decoder: Decoder<MavMessage> = Decoder::new();
        let (mut distance, mut heartbeat, mut status, mut series, mut full) = (0, 0, 0, 0, 0);
        for m in decoder.feed(&bytes).flatten() {
            assert_eq!((m.header.system_id, m.header.component_id), (1, 158));
            match m.message {
                MavMessage::DISTANCE_SENSOR(d) => {
                    assert_eq!(d.current_distance, 40);
                    distance += 1;
                }
                MavMessage::PROPSONAR_RANGE(r) => {
                    assert_eq!(r.distance_m, 0.4037, "full resolution");
                    assert!((r.distance_std_m - 0.01).abs() < 1e-6);
                    assert_eq!((r.quality, r.reflector_count, r.mic_count), (80, 1, 2));
                    full += 1;
                }
                MavMessage::HEARTBEAT(_) => heartbeat += 1,
                MavMessage::PROPSONAR_STATUS(s) => {
                    assert_eq!(s.quality, 80);
                    status += 1;
                }
                MavMessage::PROPSONAR_DELAY_SERIES(_) => series += 1,
                other => panic!("unexpected {other:?}"),
            }
        }
        assert_eq!((distance, full, heartbeat, status, series), (40, 40, 2, 2, 10));
    }
}
