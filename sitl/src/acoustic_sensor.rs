//! The simulated acoustic sensor: propsonar-sim renders the two mics for the vehicle's true wall
//! distance (propeller noise from the real recordings, self-noise, an ambient source, and arm
//! actuator noise that grows with the vehicle's speed: the paper's "vicious cycle"), then the
//! firmware's own propsonar-dsp estimator turns each frame into PROPSONAR_RANGE and
//! DISTANCE_SENSOR.

use propsonar_dialect::propsonar::{MavMessage, MavSensorOrientation};
use propsonar_dialect::{
    distance_sensor_from_estimate, propsonar_range_from_estimate, DistanceSensorConfig,
    RangeEstimate,
};
use propsonar_dsp::{Estimator, EstimatorConfig, Extraction, Geometry, Method, RustFft};
use propsonar_sim::scene::{ActuatorNoise, NoiseColor, PropellerSound, Reflection};
use propsonar_sim::{Scene, SignalModel, Simulator};

use super::sensor::{SensorFrame, SensorReading, WallSensor};

/// The simulated array: a front and a rear microphone.
const MIC_COUNT: u8 = 2;

/// Noise of the simulated room and vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcousticNoise {
    /// Per-mic self-noise, dB below the propellers' direct sound (pink).
    pub self_noise_snr_db: f64,
    /// An ambient pink source in the room (ventilation, the arm's base), dB re the propellers.
    pub ambient_db: f64,
    /// Arm actuator noise at 0.1 m/s of vehicle speed, dB re the propellers; it scales with speed.
    pub actuator_db_at_0_1_m_s: f64,
}

impl Default for AcousticNoise {
    /// A noisy lab: 20 dB self-noise SNR, a far ambient source 30 dB below the propellers, and arm
    /// actuator noise 10 dB above the propellers at 0.1 m/s (the controller's typical speed).
    /// Measured with the dsp of this commit: a side ambient source at -10 dB pulls both methods
    /// onto its own wall echo (-14 % distance), and 10 dB pink self-noise SNR breaks beam (not
    /// channel); see docs/results/demo/report.md.
    fn default() -> Self {
        AcousticNoise { self_noise_snr_db: 20.0, ambient_db: -30.0, actuator_db_at_0_1_m_s: 10.0 }
    }
}

/// A bad acoustic setup (scene or estimator configuration).
#[derive(Debug, thiserror::Error)]
pub enum AcousticSetupError {
    #[error("acoustic scene: {0}")]
    Scene(#[from] propsonar_sim::SimError),
    #[error("estimator: {0:?}")]
    Estimator(propsonar_dsp::ConfigError),
}

/// The sensor.
pub struct AcousticSensor {
    sim: Simulator,
    estimator: Estimator<RustFft>,
    front: Vec<f32>,
    rear: Vec<f32>,
    period_s: f64,
    ds_config: DistanceSensorConfig,
}

impl std::fmt::Debug for AcousticSensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AcousticSensor").field("period_s", &self.period_s).finish_non_exhaustive()
    }
}

/// The paper's vehicle with the recorded propellers (embedded in the binary; a recording that
/// cannot be loaded is an error of `Simulator::new`, never a silent switch to synthetic ones), and
/// `noise` added.
pub fn paper_scene(noise: &AcousticNoise) -> Scene {
    let sound = PropellerSound::Recorded;
    let mut scene = Scene::paper_vehicle(&sound)
        .with_self_noise(NoiseColor::Pink, noise.self_noise_snr_db)
        .with_wall_reflection(Reflection::Constant(0.9))
        // ambient source 1.5 m back and 1 m to the side of the wall point in front of the array
        .with_ambient([-1.5, 1.0, 0.0], SignalModel::Pink, noise.ambient_db);
    // ActuatorNoise's level is given at its reference speed; scale 0.1 m/s -> reference (20 log).
    let mut actuator = ActuatorNoise::arm_mount(0.0);
    actuator.level_db =
        noise.actuator_db_at_0_1_m_s + 20.0 * (actuator.reference_speed_m_s / 0.1).log10();
    scene = scene.with_actuator(actuator);
    scene
}

impl AcousticSensor {
    /// An acoustic sensor with `method`, the dsp's default configuration otherwise.
    pub fn new(
        method: Method,
        noise: &AcousticNoise,
        seed: u64,
    ) -> Result<Self, AcousticSetupError> {
        Self::with_extraction(method, Extraction::Tracked, noise, seed)
    }

    /// An acoustic sensor with `method` and `extraction`, the dsp's defaults otherwise.
    pub fn with_extraction(
        method: Method,
        extraction: Extraction,
        noise: &AcousticNoise,
        seed: u64,
    ) -> Result<Self, AcousticSetupError> {
        let scene = paper_scene(noise);
        let sample_rate_hz = scene.sample_rate_hz;
        let sim = Simulator::new(scene, seed)?;
        let config = EstimatorConfig {
            method,
            extraction,
            sample_rate_hz: sample_rate_hz as f32,
            ..EstimatorConfig::default()
        };
        let frame_len = config.frame_len;
        let estimator = Estimator::new(config, &Geometry::paper_vehicle())
            .map_err(AcousticSetupError::Estimator)?;
        Ok(AcousticSensor {
            sim,
            estimator,
            front: vec![0.0; frame_len],
            rear: vec![0.0; frame_len],
            period_s: frame_len as f64 / sample_rate_hz,
            ds_config: DistanceSensorConfig {
                orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
                ..DistanceSensorConfig::default()
            },
        })
    }
}

impl WallSensor for AcousticSensor {
    fn period_s(&self) -> f64 {
        self.period_s
    }

    fn measure(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading> {
        // The simulator runs on its own sample clock from t = 0, like the world's.
        let mut out = [&mut self.front[..], &mut self.rear[..]];
        if let Err(e) = self.sim.render_block(&mut out, frame.track) {
            tracing::warn!("acoustic sensor: render failed: {e}");
            return None;
        }
        match self.estimator.process_frame(&self.front, &self.rear) {
            Ok(e) => Some(SensorReading {
                distance_m: f64::from(e.distance_m),
                quality: e.quality,
                variance_m2: Some(f64::from(e.variance_m2)),
                detected: e.detected,
                delay_s: Some(f64::from(e.delay_s)),
            }),
            Err(e) => {
                tracing::warn!("acoustic sensor: estimator refused a frame: {e:?}");
                None
            }
        }
    }

    fn message(&self, time_boot_ms: u32, r: &SensorReading) -> MavMessage {
        MavMessage::DISTANCE_SENSOR(distance_sensor_from_estimate(
            &self.ds_config,
            time_boot_ms,
            r.distance_m as f32,
            r.quality,
            r.variance_m2.map_or(f32::NAN, |v| v as f32),
            r.detected,
        ))
    }

    fn full_range_message(&self, time_usec: u64, r: &SensorReading) -> Option<MavMessage> {
        let estimate = RangeEstimate {
            distance_m: r.distance_m as f32,
            delay_s: r.delay_s.map_or(f32::NAN, |d| d as f32),
            quality: r.quality,
            variance_m2: r.variance_m2.map_or(f32::NAN, |v| v as f32),
            detected: r.detected,
            mic_count: MIC_COUNT,
        };
        Some(MavMessage::PROPSONAR_RANGE(propsonar_range_from_estimate(
            &self.ds_config,
            time_usec,
            &estimate,
        )))
    }

    fn delay_series(&self) -> Option<Vec<f32>> {
        Some(self.estimator.delay_series().to_vec())
    }
}
