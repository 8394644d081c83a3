//! Optional yaw hold normal to the wall, from the wall normal's azimuth a microphone array
//! measures (PROPSONAR_RANGE.azimuth_rad, body frame, + right): the commanded heading turns by a
//! rate-limited share of the measured azimuth per second (and stops turning while it leads the
//! vehicle's heading by that azimuth), so the array turns to face the wall. Off by default. Sans-IO: every update carries `now`; the caller (the session)
//! replaces a setpoint's yaw with [`YawHold::target_yaw_rad`] when it has one.

use serde::{Deserialize, Serialize};

use crate::setpoint::Setpoint;
use crate::Instant;

/// Share of the measured azimuth corrected per second (1 /s): a first-order turn with a 2 s time
/// constant, slow against the array's 20 Hz estimates and their degree-level scatter.
pub const DEFAULT_GAIN_PER_S: f64 = 0.5;
/// Fastest commanded turn (rad/s): 15 deg/s, gentle beside a wall 0.1-1 m away.
pub const DEFAULT_MAX_RATE_RAD_S: f64 = 15.0 * core::f64::consts::PI / 180.0;
/// Azimuths within this of the normal are not corrected (rad): 2 deg, about the array's scatter
/// at 20 dB (docs/results/array-sweep.csv).
pub const DEFAULT_DEADBAND_RAD: f64 = 2.0 * core::f64::consts::PI / 180.0;
/// Estimates below this quality (0..=100) do not move the heading (as the distance's MIN_QUALITY).
pub const DEFAULT_MIN_QUALITY: u8 = 20;
/// Longest gap between updates that is integrated (s); after a longer one the step restarts.
const MAX_STEP_S: f64 = 0.5;

/// Configuration of the yaw hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct YawHoldConfig {
    /// Off by default: the heading stays the one latched at the start.
    pub enabled: bool,
    pub gain_per_s: f64,
    pub max_rate_rad_s: f64,
    pub deadband_rad: f64,
    pub min_quality: u8,
}

impl Default for YawHoldConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            gain_per_s: DEFAULT_GAIN_PER_S,
            max_rate_rad_s: DEFAULT_MAX_RATE_RAD_S,
            deadband_rad: DEFAULT_DEADBAND_RAD,
            min_quality: DEFAULT_MIN_QUALITY,
        }
    }
}

impl YawHoldConfig {
    /// True when every number is finite and non-negative (gain and rate > 0).
    pub fn is_valid(&self) -> bool {
        self.gain_per_s.is_finite()
            && self.gain_per_s > 0.0
            && self.max_rate_rad_s.is_finite()
            && self.max_rate_rad_s > 0.0
            && self.deadband_rad.is_finite()
            && self.deadband_rad >= 0.0
    }
}

/// The yaw hold's state: the heading it commands.
#[derive(Debug, Clone, PartialEq)]
pub struct YawHold {
    config: YawHoldConfig,
    target_yaw_rad: Option<f64>,
    last: Option<Instant>,
}

/// `a` wrapped to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    let w = a.rem_euclid(tau);
    if w > core::f64::consts::PI {
        w - tau
    } else {
        w
    }
}

impl YawHold {
    pub fn new(config: YawHoldConfig) -> Self {
        Self { config, target_yaw_rad: None, last: None }
    }

    /// The heading to command (rad, NED yaw, wrapped); None while off or before a usable estimate.
    pub fn target_yaw_rad(&self) -> Option<f64> {
        self.target_yaw_rad
    }

    /// One array estimate at `now`: the vehicle's heading (rad, NED yaw) and the measured wall
    /// normal's azimuth (rad, body frame, + right) with the estimate's quality. Ignored while
    /// off, for a non-finite angle or heading, or below `min_quality`.
    pub fn update(&mut self, now: Instant, heading_rad: f64, azimuth_rad: f64, quality: u8) {
        let usable = self.config.enabled
            && self.config.is_valid()
            && heading_rad.is_finite()
            && azimuth_rad.is_finite()
            && quality >= self.config.min_quality;
        if !usable {
            return;
        }
        let dt = match self.last {
            Some(t) if now > t => now.saturating_duration_since(t).as_secs_f64().min(MAX_STEP_S),
            _ => 0.0,
        };
        self.last = Some(now);
        let error = wrap_pi(azimuth_rad);
        let turn = if error.abs() <= self.config.deadband_rad {
            0.0
        } else {
            let limit = self.config.max_rate_rad_s * dt;
            (self.config.gain_per_s * dt * error).clamp(-limit, limit)
        };
        // The target integrates the turns (the vehicle's own yaw lag does not slow the hold), and
        // stops integrating while it already leads the heading by the measured azimuth or more:
        // a vehicle that does not turn does not wind the target up past the wall's normal.
        let target = self.target_yaw_rad.unwrap_or(heading_rad);
        let lead = wrap_pi(target - heading_rad);
        let wound_up = lead * error > 0.0 && lead.abs() >= error.abs();
        let turn = if wound_up { 0.0 } else { turn };
        self.target_yaw_rad = Some(wrap_pi(target + turn));
    }

    /// Replaces `setpoint`'s yaw with the held heading, when there is one.
    pub fn apply(&self, setpoint: &mut Setpoint) {
        if let Some(yaw) = self.target_yaw_rad {
            setpoint.yaw_rad = yaw;
        }
    }

    /// Forgets the heading (the hold disengaged).
    pub fn reset(&mut self) {
        self.target_yaw_rad = None;
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setpoint::SetpointKind;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    const SEED: u64 = 1616;
    /// 20 estimates per second (the array's rate at N = 2048, 44.1 kHz).
    const STEP_S: f64 = 0.05;

    fn on() -> YawHoldConfig {
        YawHoldConfig { enabled: true, ..YawHoldConfig::default() }
    }

    /// A vehicle whose heading follows the commanded yaw with a 0.3 s lag, facing a wall whose
    /// normal points at `wall_heading_rad` (NED), measured with 1 deg of noise; (final heading,
    /// fastest change of the commanded heading).
    fn fly(
        config: YawHoldConfig,
        start_heading: f64,
        wall_heading: f64,
        seconds: f64,
    ) -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        let noise = Normal::new(0.0, 1f64.to_radians()).expect("normal");
        let mut hold = YawHold::new(config);
        let mut heading = start_heading;
        let mut max_rate = 0.0f64;
        let mut last_target: Option<f64> = None;
        let steps = (seconds / STEP_S) as u64;
        for k in 0..steps {
            let now = Instant::from_secs_f64(k as f64 * STEP_S);
            let azimuth = wrap_pi(wall_heading - heading) + noise.sample(&mut rng);
            hold.update(now, heading, azimuth, 80);
            if let Some(target) = hold.target_yaw_rad() {
                if let Some(last) = last_target {
                    max_rate = max_rate.max(wrap_pi(target - last).abs() / STEP_S);
                }
                last_target = Some(target);
                heading = wrap_pi(heading + wrap_pi(target - heading) * (STEP_S / 0.3).min(1.0));
            }
        }
        (heading, max_rate)
    }

    #[test]
    fn the_heading_turns_to_face_the_wall_within_the_rate_limit() {
        for (start, wall) in [(0.0, 30f64.to_radians()), (0.5, -0.4), (3.0, -3.0)] {
            let (heading, max_rate) = fly(on(), start, wall, 20.0);
            let off = wrap_pi(wall - heading).abs().to_degrees();
            assert!(off < 3.0, "start {start} wall {wall}: {off} deg off after 20 s");
            assert!(
                max_rate <= DEFAULT_MAX_RATE_RAD_S + 1e-9,
                "commanded {} deg/s",
                max_rate.to_degrees()
            );
        }
        // Across +-pi: the short way round (0.28 rad), not the long one.
        let (heading, _) = fly(on(), 3.0, -3.0, 2.0);
        assert!(heading.abs() > 2.9, "went the long way: {heading}");
    }

    #[test]
    fn off_by_default_low_quality_and_nan_leave_the_setpoint_alone() {
        let mut hold = YawHold::new(YawHoldConfig::default());
        hold.update(Instant::from_secs_f64(1.0), 0.2, 0.5, 90);
        assert_eq!(hold.target_yaw_rad(), None, "off by default");
        let mut hold = YawHold::new(on());
        hold.update(Instant::from_secs_f64(1.0), 0.2, 0.5, DEFAULT_MIN_QUALITY - 1);
        hold.update(Instant::from_secs_f64(1.1), 0.2, f64::NAN, 90);
        hold.update(Instant::from_secs_f64(1.2), f64::NAN, 0.5, 90);
        assert_eq!(hold.target_yaw_rad(), None);
        let mut setpoint = Setpoint {
            kind: SetpointKind::Velocity { forward_m_s: 0.0, velocity_ned_m_s: [0.0; 3] },
            yaw_rad: 1.25,
            commanded_distance_m: None,
            hold: None,
        };
        hold.apply(&mut setpoint);
        assert_eq!(setpoint.yaw_rad, 1.25);
        // A usable estimate: the setpoint gets the held heading; reset forgets it.
        hold.update(Instant::from_secs_f64(1.3), 0.2, 0.5, 90);
        hold.update(Instant::from_secs_f64(1.35), 0.2, 0.5, 90);
        hold.apply(&mut setpoint);
        let want = 0.2 + (DEFAULT_GAIN_PER_S * 0.05 * 0.5).min(DEFAULT_MAX_RATE_RAD_S * 0.05);
        assert!((setpoint.yaw_rad - want).abs() < 1e-9, "{}", setpoint.yaw_rad);
        hold.reset();
        assert_eq!(hold.target_yaw_rad(), None);
    }

    #[test]
    fn a_vehicle_that_does_not_turn_does_not_wind_the_target_up() {
        let mut hold = YawHold::new(on());
        for k in 0..400 {
            hold.update(Instant::from_secs_f64(f64::from(k) * STEP_S), 0.1, 30f64.to_radians(), 90);
        }
        let lead = wrap_pi(hold.target_yaw_rad().expect("held") - 0.1).to_degrees();
        assert!(
            (29.0..=30.0 + DEFAULT_MAX_RATE_RAD_S.to_degrees() * STEP_S).contains(&lead),
            "{lead}"
        );
    }

    #[test]
    fn inside_the_deadband_the_heading_is_held() {
        let mut hold = YawHold::new(on());
        for k in 0..40 {
            hold.update(Instant::from_secs_f64(f64::from(k) * STEP_S), 0.7, 1f64.to_radians(), 90);
        }
        assert_eq!(hold.target_yaw_rad(), Some(0.7));
    }

    #[test]
    fn the_config_reads_from_toml_with_defaults_and_refuses_unknown_keys() {
        let c: YawHoldConfig = toml::from_str("enabled = true").expect("parses");
        assert_eq!(c, on());
        assert!(toml::from_str::<YawHoldConfig>("enable = true").is_err());
        assert!(!YawHoldConfig { gain_per_s: 0.0, ..on() }.is_valid());
    }
}
