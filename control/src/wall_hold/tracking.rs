//! The tracking law: a rate-limited reference that walks towards "wall minus target" with the
//! target's rate as feed-forward, plus a banded, bounded integral that removes a steady push.

use propsonar_time::{Duration, Instant};

use crate::config::ControllerConfig;
use crate::inputs::Target;

/// Longest control step integrated at once: a late poll must not kick the reference.
const MAX_TICK: Duration = Duration::from_millis(200);

/// Reference, integral and the time of the last control tick.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TrackingLaw {
    max_speed_m_s: f64,
    reference_gain_per_s: f64,
    integral_gain_per_s: f64,
    integral_limit_m: f64,
    integral_band_m: f64,
    reference_m: Option<f64>,
    integral_m: f64,
    last_tick: Option<Instant>,
}

impl TrackingLaw {
    pub(crate) fn new(config: &ControllerConfig) -> Self {
        TrackingLaw {
            max_speed_m_s: config.max_speed_m_s,
            reference_gain_per_s: config.reference_gain_per_s,
            integral_gain_per_s: config.integral_gain_per_s,
            integral_limit_m: config.integral_limit_m,
            integral_band_m: config.integral_band_m,
            reference_m: None,
            integral_m: 0.0,
            last_tick: None,
        }
    }

    /// Engaged: the reference restarts from the vehicle and the first tick integrates nothing.
    pub(crate) fn engage(&mut self) {
        self.reference_m = None;
        self.last_tick = None;
    }

    /// The reference restarts from the vehicle at the next command (holds, a new wall).
    pub(crate) fn reset_reference(&mut self) {
        self.reference_m = None;
    }

    /// A control tick at `now`: the step to integrate (s), 0 on the first tick, at most
    /// [`MAX_TICK`].
    pub(crate) fn tick(&mut self, now: Instant) -> f64 {
        let dt_s = self.last_tick.map_or(0.0, |t| (now - t).min(MAX_TICK).as_secs_f64());
        self.last_tick = Some(now);
        dt_s
    }

    /// Advances the reference by `dt_s` towards `wall_m - target`; returns the commanded forward
    /// coordinate and the reference's velocity (the feed-forward, m/s).
    pub(crate) fn command(
        &mut self,
        dt_s: f64,
        wall_m: f64,
        target: Target,
        forward_now_m: f64,
    ) -> (f64, f64) {
        let desired_m = wall_m - target.distance_m;
        // Target distance growing = moving away from the wall = forward coordinate shrinking.
        let feedforward_m_s = -target.rate_m_s;
        let v_max = self.max_speed_m_s;
        let reference_m = *self.reference_m.get_or_insert(forward_now_m);
        let reference_rate = (feedforward_m_s
            + self.reference_gain_per_s * (desired_m - reference_m))
            .clamp(-v_max, v_max);
        let reference_m = reference_m + reference_rate * dt_s;
        self.reference_m = Some(reference_m);
        let error_m = reference_m - forward_now_m;
        if error_m.abs() < self.integral_band_m {
            let limit = self.integral_limit_m;
            self.integral_m =
                (self.integral_m + self.integral_gain_per_s * error_m * dt_s).clamp(-limit, limit);
        }
        (reference_m + self.integral_m, reference_rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_capped_and_the_reference_is_rate_limited() {
        let config = ControllerConfig::default();
        let mut law = TrackingLaw::new(&config);
        assert_eq!(law.tick(Instant::from_millis(1_000)), 0.0, "first tick");
        assert_eq!(law.tick(Instant::from_millis(1_050)), 0.05);
        assert_eq!(law.tick(Instant::from_millis(5_000)), 0.2, "a late poll is capped");
        // wall 2 m ahead, target 0.5 m: desired 1.5 m, far beyond one step at the speed limit
        let v_max = config.max_speed_m_s;
        let (command_m, rate_m_s) = law.command(0.05, 2.0, Target::hold_at(0.5), 0.0);
        assert_eq!(rate_m_s, v_max);
        // the reference moved one rate-limited step; the integral adds gain x error x dt on top
        let integral_m = config.integral_gain_per_s * (v_max * 0.05) * 0.05;
        assert!((command_m - (v_max * 0.05 + integral_m)).abs() < 1e-12, "{command_m}");
        law.reset_reference();
        let (command_m, _) = law.command(0.0, 2.0, Target::hold_at(0.5), 0.3);
        let expected_m = 0.3 + integral_m; // dt 0: the integral holds
        assert!((command_m - expected_m).abs() < 1e-12, "restarts from the vehicle: {command_m}");
    }

    #[test]
    fn the_integral_grows_against_a_steady_offset_and_stays_bounded() {
        let config = ControllerConfig::default();
        let mut law = TrackingLaw::new(&config);
        // the vehicle stays 5 mm short of the reference at the desired point
        let mut last = 0.0;
        for _ in 0..2_000 {
            let (command_m, _) = law.command(0.05, 2.0, Target::hold_at(0.5), 1.495);
            last = command_m;
        }
        let integral_m = last - 1.5;
        assert!(integral_m > 0.0 && integral_m <= config.integral_limit_m + 1e-12, "{integral_m}");
        law.engage();
        assert_eq!(law.tick(Instant::ZERO), 0.0, "engaging restarts the clock");
    }
}
