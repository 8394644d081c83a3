//! Controller configuration: control law, output kind, gains, safety limits; with defaults whose
//! origin is stated next to each constant.

use serde::{Deserialize, Serialize};

/// Estimates older than this are stale and the controller holds (DESIGN.md: DISTANCE_SENSOR
/// consumers time out after 500 ms; the issue asks for > 0.5 s).
pub const ESTIMATE_STALE_S: f64 = 0.5;
/// LOCAL_POSITION_NED older than this is stale (autopilots stream it at 4-50 Hz; 0.5 s is several
/// missed messages at the slowest common rate).
pub const POSITION_STALE_S: f64 = 0.5;
/// Closest wall distance ever commanded, from the array centre. The paper's closed-loop tests go
/// down to 120 mm; 80 mm leaves room for a 40 mm overshoot below the lowest paper target.
pub const MIN_WALL_DISTANCE_M: f64 = 0.08;
/// Estimates below this quality (0..100, DISTANCE_SENSOR signal_quality semantics: 1 = invalid)
/// are rejected.
pub const MIN_QUALITY: u8 = 20;
/// Largest position step commanded relative to the vehicle's position (m): bounds what one bad
/// message can do; the paper's largest step is 80 mm.
pub const MAX_STEP_M: f64 = 0.25;
/// Largest commanded speed along the wall normal (m/s): a 80 mm paper step takes ~1.3 s at this
/// speed, well inside the paper's 3.8 s rangefinder rise time.
pub const MAX_SPEED_M_S: f64 = 0.06;
/// Paper mode proportional gain: x_c = Kp (x_t - x_p) at the estimate rate. The paper does not give
/// Kp; with the SITL vehicle (position loop P = 1 /s, like ArduPilot's PSC_POSXY_P default) this
/// value reproduces the paper's rangefinder rise time of about 3.8 s.
pub const PAPER_KP: f64 = 0.55;

/// Plausibility window (s): the issue asks for a 1 cm/s creep to be caught within 1 s.
pub const PLAUSIBILITY_WINDOW_S: f64 = 1.0;
/// Plausibility bound in standard deviations of the window's drift, with the noise the wall filter
/// assumes (`measurement_std_m`, 12 mm, several times an honest sensor's scatter): honest sensors
/// stay far below it (tested over 10 min), a 200 Hz forger's 1 cm in 1 s is above it.
pub const PLAUSIBILITY_SIGMA: f64 = 3.0;
/// Drift below this never trips (m): residual odometry/latency mismatch during 6 cm/s steps.
pub const PLAUSIBILITY_FLOOR_M: f64 = 0.006;
/// Noise of the local position estimate at each end of a window (m): EKF-grade, 1 mm/sqrt(s)
/// drift over a 1 s window split between both ends.
pub const POSITION_NOISE_M: f64 = 0.0005;
/// Plausibility is judged from this long after the first estimate (s). The acoustic tracker
/// settles over its first seconds (seen: 12-14 mm of implied-wall drift before 3 s in the SITL),
/// well inside the default bound, so nothing is skipped by default.
pub const PLAUSIBILITY_WARMUP_S: f64 = 0.0;
/// How wrong the assumed sensor latency may be (s). 0 by default: 0.25 s (the acoustic estimate's
/// averaging lag) lets a spoofed creep through while the vehicle moves (1 of 1000 campaign runs
/// then commanded 74 mm); with 0 a paper-law step on the paper extraction trips (see report).
pub const LATENCY_UNCERTAINTY_S: f64 = 0.0;
/// Fewest samples in a window before it is judged.
pub const PLAUSIBILITY_MIN_SAMPLES: u32 = 8;

/// Which control law computes the setpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ControlLaw {
    /// The paper's law: x_c = Kp (x_t - x_p), one setpoint per accepted estimate.
    Paper,
    /// The default: the wall's position in the local frame is tracked by fusing estimates with the
    /// vehicle's own odometry (Kalman filter, quality and innovation gating), a rate-limited
    /// reference with target feed-forward, and integral action against constant pushes.
    #[default]
    Tracking,
}

/// What kind of setpoint goes to the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum OutputKind {
    /// Position targets (do not time out in ArduPilot GUIDED; the only kind PX4 gets from us).
    #[default]
    Position,
    /// Velocity targets (ArduPilot stops after GUID_TIMEOUT if the companion dies).
    Velocity,
}

/// A configuration value outside its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A numeric field is out of range or not finite.
    #[error("controller config: {field} = {value} is out of range ({range})")]
    OutOfRange { field: &'static str, value: f64, range: &'static str },
}

/// Everything the wall-hold controller needs to know up front.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    pub law: ControlLaw,
    pub output: OutputKind,
    /// Never command a wall distance below this (m).
    pub min_distance_m: f64,
    /// Estimates with quality below this are rejected.
    pub min_quality: u8,
    /// Hold when the last accepted estimate is older than this (s).
    pub estimate_stale_s: f64,
    /// Hold when the last LOCAL_POSITION_NED is older than this (s).
    pub position_stale_s: f64,
    /// Largest commanded step from the vehicle's position (m).
    pub max_step_m: f64,
    /// Largest commanded speed along the wall normal (m/s).
    pub max_speed_m_s: f64,
    /// Paper mode: proportional gain Kp (dimensionless, position correction per metre of error).
    pub paper_kp: f64,
    /// Tracking: gain pulling the reference towards the desired position (1/s), before rate limit.
    pub reference_gain_per_s: f64,
    /// Tracking: integral gain on the position error (1/s).
    pub integral_gain_per_s: f64,
    /// Tracking: integral state bound (m).
    pub integral_limit_m: f64,
    /// Tracking: integrate only while |reference - position| is below this (m) (anti-windup).
    pub integral_band_m: f64,
    /// Velocity output: velocity per metre of position error (1/s).
    pub velocity_gain_per_s: f64,
    /// Tracking: wall filter process noise (m^2/s): odometry drift and wall motion.
    pub wall_process_noise_m2_s: f64,
    /// Tracking: measurement std assumed when the estimate carries no variance (m).
    pub measurement_std_m: f64,
    /// Tracking: innovation gate in standard deviations of the innovation.
    pub gate_sigma: f64,
    /// Tracking: innovations smaller than this are never rejected (m).
    pub gate_floor_m: f64,
    /// Tracking: after this many consecutive rejected estimates the wall filter re-initialises.
    pub reacquire_after: u32,
    /// Age of an estimate's audio when it arrives (s): odometry is looked up at now - latency.
    pub sensor_latency_s: f64,
    /// Plausibility: sliding window over which the implied wall's drift is judged (s).
    pub plausibility_window_s: f64,
    /// Plausibility: bound in standard deviations of the drift.
    pub plausibility_sigma: f64,
    /// Plausibility: drift below this never trips (m).
    pub plausibility_floor_m: f64,
    /// Plausibility: local position estimate noise over a window (m).
    pub position_noise_m: f64,
    /// Plausibility: fewest samples in a judged window.
    pub plausibility_min_samples: u32,
    /// Plausibility: nothing is judged until this long after the first estimate (s).
    pub plausibility_warmup_s: f64,
    /// Plausibility: how wrong `sensor_latency_s` may be (s); widens the bound while the speed
    /// along the wall normal changes.
    pub latency_uncertainty_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            law: ControlLaw::Tracking,
            output: OutputKind::Position,
            min_distance_m: MIN_WALL_DISTANCE_M,
            min_quality: MIN_QUALITY,
            estimate_stale_s: ESTIMATE_STALE_S,
            position_stale_s: POSITION_STALE_S,
            max_step_m: MAX_STEP_M,
            max_speed_m_s: MAX_SPEED_M_S,
            paper_kp: PAPER_KP,
            // ~0.25 s time constant: the rate limit, not this gain, shapes steps.
            reference_gain_per_s: 4.0,
            // removes a constant push's offset in a few seconds without adding overshoot.
            integral_gain_per_s: 0.6,
            integral_limit_m: 0.04,
            integral_band_m: 0.015,
            velocity_gain_per_s: 1.0,
            // 5 mm/sqrt(s) of odometry drift (EKF-grade local position over seconds).
            wall_process_noise_m2_s: 2.5e-5,
            // typical beam scatter at 0.1-0.3 m in the paper's open-loop test (Table I is worse
            // because it spans to 0.7 m).
            measurement_std_m: 0.012,
            gate_sigma: 4.0,
            gate_floor_m: 0.03,
            // ~0.4 s of consistent disagreement at a 21.5 Hz estimate rate.
            reacquire_after: 8,
            // one 2048-sample frame at 44.1 kHz is 46 ms; its centre is 23 ms old at the end.
            sensor_latency_s: 0.03,
            plausibility_window_s: PLAUSIBILITY_WINDOW_S,
            plausibility_sigma: PLAUSIBILITY_SIGMA,
            plausibility_floor_m: PLAUSIBILITY_FLOOR_M,
            position_noise_m: POSITION_NOISE_M,
            plausibility_min_samples: PLAUSIBILITY_MIN_SAMPLES,
            plausibility_warmup_s: PLAUSIBILITY_WARMUP_S,
            latency_uncertainty_s: LATENCY_UNCERTAINTY_S,
        }
    }
}

impl ControllerConfig {
    /// Checks every field against its range; the controller refuses an invalid configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        /// (field, value, lowest, highest, whether the lowest is allowed, the range as text)
        type Check = (&'static str, f64, f64, f64, bool, &'static str);
        let checks: [Check; 23] = [
            ("min_distance_m", self.min_distance_m, 0.0, 5.0, false, "(0, 5] m"),
            ("estimate_stale_s", self.estimate_stale_s, 0.0, 10.0, false, "(0, 10] s"),
            ("position_stale_s", self.position_stale_s, 0.0, 10.0, false, "(0, 10] s"),
            ("max_step_m", self.max_step_m, 0.0, 2.0, false, "(0, 2] m"),
            ("max_speed_m_s", self.max_speed_m_s, 0.0, 2.0, false, "(0, 2] m/s"),
            ("paper_kp", self.paper_kp, 0.0, 10.0, false, "(0, 10]"),
            ("reference_gain_per_s", self.reference_gain_per_s, 0.0, 100.0, false, "(0, 100] /s"),
            ("integral_gain_per_s", self.integral_gain_per_s, 0.0, 100.0, true, "[0, 100] /s"),
            ("integral_limit_m", self.integral_limit_m, 0.0, 1.0, true, "[0, 1] m"),
            ("integral_band_m", self.integral_band_m, 0.0, 1.0, true, "[0, 1] m"),
            ("velocity_gain_per_s", self.velocity_gain_per_s, 0.0, 100.0, false, "(0, 100] /s"),
            ("wall_process_noise_m2_s", self.wall_process_noise_m2_s, 0.0, 1.0, true, "[0, 1]"),
            ("measurement_std_m", self.measurement_std_m, 0.0, 1.0, false, "(0, 1] m"),
            ("gate_sigma", self.gate_sigma, 0.0, 100.0, false, "(0, 100]"),
            ("gate_floor_m", self.gate_floor_m, 0.0, 5.0, true, "[0, 5] m"),
            ("sensor_latency_s", self.sensor_latency_s, 0.0, 1.0, true, "[0, 1] s"),
            ("plausibility_window_s", self.plausibility_window_s, 0.1, 60.0, true, "[0.1, 60] s"),
            ("plausibility_sigma", self.plausibility_sigma, 0.0, 100.0, false, "(0, 100]"),
            ("plausibility_floor_m", self.plausibility_floor_m, 0.0, 1.0, true, "[0, 1] m"),
            ("position_noise_m", self.position_noise_m, 0.0, 1.0, true, "[0, 1] m"),
            ("plausibility_warmup_s", self.plausibility_warmup_s, 0.0, 60.0, true, "[0, 60] s"),
            ("latency_uncertainty_s", self.latency_uncertainty_s, 0.0, 5.0, true, "[0, 5] s"),
            (
                "plausibility_min_samples",
                f64::from(self.plausibility_min_samples),
                3.0,
                1000.0,
                true,
                "3..=1000",
            ),
        ];
        for (field, value, low, high, low_ok, range) in checks {
            let above = if low_ok { value >= low } else { value > low };
            if !(value.is_finite() && above && value <= high) {
                return Err(ConfigError::OutOfRange { field, value, range });
            }
        }
        if self.min_quality > 100 {
            return Err(ConfigError::OutOfRange {
                field: "min_quality",
                value: f64::from(self.min_quality),
                range: "0..=100",
            });
        }
        if !(1..=1000).contains(&self.reacquire_after) {
            return Err(ConfigError::OutOfRange {
                field: "reacquire_after",
                value: f64::from(self.reacquire_after),
                range: "1..=1000",
            });
        }
        Ok(())
    }
}
