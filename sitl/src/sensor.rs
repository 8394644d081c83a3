//! What the SITL world needs from a wall sensor model (optical rangefinder or acoustic): one
//! reading per frame from the true distance track, plus how it is sent as DISTANCE_SENSOR (and,
//! for the acoustic sensor, PROPSONAR_RANGE at full resolution).

use propsonar_dialect::propsonar::{
    MavDistanceSensor, MavMessage, MavSensorOrientation, DISTANCE_SENSOR_DATA,
};
use propsonar_dialect::{distance_sensor_from_estimate, DistanceSensorConfig};

use propsonar_time::Instant;

use super::rangefinder::{Rangefinder, MAX_RANGE_M, MOUNT_OFFSET_M, READING_PERIOD_S};

/// One reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    pub distance_m: f64,
    /// 0..=100.
    pub quality: u8,
    pub variance_m2: Option<f64>,
    pub detected: bool,
    /// The echo delay the distance came from (s), where the sensor measures one.
    pub delay_s: Option<f64>,
}

/// What a sensor measures over one of its frames `[t0, t1]`: the true array-to-wall distance at
/// any time in it (`track` takes seconds since the epoch: the acoustic simulator's per-sample
/// clock) and the vehicle's speed (for motion-dependent noise).
#[derive(Clone, Copy)]
pub struct SensorFrame<'a> {
    pub t0: Instant,
    pub t1: Instant,
    pub track: &'a dyn Fn(f64) -> f64,
    pub speed_m_s: f64,
}

impl std::fmt::Debug for SensorFrame<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SensorFrame")
            .field("t0", &self.t0)
            .field("t1", &self.t1)
            .field("speed_m_s", &self.speed_m_s)
            .finish_non_exhaustive()
    }
}

/// A wall sensor model driven by the simulated truth.
pub trait WallSensor: std::fmt::Debug + Send {
    /// Time between readings (s). `f64`: a frame is samples / sample rate, not a whole number of
    /// nanoseconds, and the sensor's frame clock must not drift from its sample clock.
    fn period_s(&self) -> f64;
    /// The reading for `frame`.
    fn measure(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading>;
    /// The reading as DISTANCE_SENSOR.
    fn message(&self, time_boot_ms: u32, reading: &SensorReading) -> MavMessage;
    /// The reading at full resolution (PROPSONAR_RANGE), sent just before its DISTANCE_SENSOR by
    /// sensors that have one (the acoustic sensor, as the firmware does).
    fn full_range_message(&self, _time_usec: u64, _reading: &SensorReading) -> Option<MavMessage> {
        None
    }
    /// The latest delay series (acoustic only), for the report's heatmap.
    fn delay_series(&self) -> Option<Vec<f32>> {
        None
    }
}

/// A sensor wrapped around another that changes only its readings (faults, the web view's tap):
/// the rest of [`WallSensor`] is the inner sensor's.
pub trait SensorWrapper: std::fmt::Debug + Send {
    /// The wrapped sensor.
    fn inner(&self) -> &dyn WallSensor;
    /// The reading for `frame`, made from the inner sensor's.
    fn measure_wrapped(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading>;
}

impl<T: SensorWrapper> WallSensor for T {
    fn period_s(&self) -> f64 {
        self.inner().period_s()
    }

    fn measure(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading> {
        self.measure_wrapped(frame)
    }

    fn message(&self, time_boot_ms: u32, reading: &SensorReading) -> MavMessage {
        self.inner().message(time_boot_ms, reading)
    }

    fn full_range_message(&self, time_usec: u64, reading: &SensorReading) -> Option<MavMessage> {
        self.inner().full_range_message(time_usec, reading)
    }

    fn delay_series(&self) -> Option<Vec<f32>> {
        self.inner().delay_series()
    }
}

/// The rangefinder as a `WallSensor`: DISTANCE_SENSOR type LASER, id 1, forward.
#[derive(Debug, Clone)]
pub struct RangefinderSensor {
    inner: Rangefinder,
}

impl RangefinderSensor {
    pub fn new(seed: u64) -> Self {
        RangefinderSensor { inner: Rangefinder::new(seed) }
    }
}

impl WallSensor for RangefinderSensor {
    fn period_s(&self) -> f64 {
        READING_PERIOD_S
    }

    fn measure(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading> {
        let (t0_s, t1_s) = (frame.t0.as_secs_f64(), frame.t1.as_secs_f64());
        // a time-of-flight reading integrates over its timing budget: take the middle.
        let d = (frame.track)(0.5 * (t0_s + t1_s));
        self.inner.read(t1_s, d).map(|distance_m| SensorReading {
            distance_m,
            quality: 100,
            variance_m2: None,
            detected: true,
            delay_s: None,
        })
    }

    fn message(&self, time_boot_ms: u32, r: &SensorReading) -> MavMessage {
        let config = DistanceSensorConfig {
            min_distance_m: 0.01,
            max_distance_m: (MAX_RANGE_M - MOUNT_OFFSET_M) as f32,
            orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
            id: 1,
            ..Default::default()
        };
        let mut ds: DISTANCE_SENSOR_DATA = distance_sensor_from_estimate(
            &config,
            time_boot_ms,
            r.distance_m as f32,
            r.quality,
            r.variance_m2.map_or(f32::NAN, |v| v as f32),
            r.detected,
        );
        ds.mavtype = MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER;
        MavMessage::DISTANCE_SENSOR(ds)
    }
}
