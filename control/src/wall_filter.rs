//! One-dimensional Kalman filter for the wall's position along the wall normal in the local frame:
//! each estimate d taken at odometry position p says "the wall is at p + d". Innovation gating
//! rejects outliers; consistent disagreement re-initialises the filter.

use propsonar_time::Instant;

/// Outcome of offering one measurement to the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallUpdate {
    /// First measurement: the filter starts from it.
    Initialised,
    /// Measurement fused.
    Accepted { innovation_m: f64 },
    /// Measurement rejected by the innovation gate.
    Rejected { innovation_m: f64 },
    /// Too many consecutive rejections: the filter restarted from this measurement.
    Reacquired,
}

/// Gating and noise parameters (see `ControllerConfig` for meanings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallFilterParams {
    pub process_noise_m2_s: f64,
    pub gate_sigma: f64,
    pub gate_floor_m: f64,
    pub reacquire_after: u32,
}

/// Wall position estimate and its variance.
#[derive(Debug, Clone, PartialEq)]
pub struct WallFilter {
    params: WallFilterParams,
    state: Option<WallState>,
    consecutive_rejects: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct WallState {
    wall_m: f64,
    variance_m2: f64,
    updated: Instant,
}

impl WallFilter {
    pub fn new(params: WallFilterParams) -> Self {
        WallFilter { params, state: None, consecutive_rejects: 0 }
    }

    /// The wall's forward coordinate (m) and its variance, predicted to `now`.
    pub fn wall_m(&self, now: Instant) -> Option<(f64, f64)> {
        self.state.map(|s| {
            let dt_s = (now - s.updated).as_secs_f64();
            (s.wall_m, s.variance_m2 + self.params.process_noise_m2_s * dt_s)
        })
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.state = None;
        self.consecutive_rejects = 0;
    }

    /// Offers the measurement "wall at `wall_measured_m`" with variance `variance_m2` at `now`.
    pub fn update(&mut self, now: Instant, wall_measured_m: f64, variance_m2: f64) -> WallUpdate {
        let Some((wall_m, predicted_var)) = self.wall_m(now) else {
            self.restart(now, wall_measured_m, variance_m2);
            return WallUpdate::Initialised;
        };
        let innovation_m = wall_measured_m - wall_m;
        let innovation_var = predicted_var + variance_m2;
        let gate_m = (self.params.gate_sigma * innovation_var.sqrt()).max(self.params.gate_floor_m);
        if innovation_m.abs() > gate_m {
            self.consecutive_rejects += 1;
            if self.consecutive_rejects >= self.params.reacquire_after {
                self.restart(now, wall_measured_m, variance_m2);
                return WallUpdate::Reacquired;
            }
            return WallUpdate::Rejected { innovation_m };
        }
        self.consecutive_rejects = 0;
        let gain = predicted_var / innovation_var;
        self.state = Some(WallState {
            wall_m: wall_m + gain * innovation_m,
            variance_m2: (1.0 - gain) * predicted_var,
            updated: now,
        });
        WallUpdate::Accepted { innovation_m }
    }

    fn restart(&mut self, now: Instant, wall_m: f64, variance_m2: f64) {
        self.consecutive_rejects = 0;
        self.state = Some(WallState { wall_m, variance_m2, updated: now });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `i` steps of 50 ms after the epoch.
    fn at_step(i: u64) -> Instant {
        Instant::from_millis(50 * i)
    }

    fn params() -> WallFilterParams {
        WallFilterParams {
            process_noise_m2_s: 2.5e-5,
            gate_sigma: 4.0,
            gate_floor_m: 0.03,
            reacquire_after: 5,
        }
    }

    #[test]
    fn converges_to_the_mean_of_noisy_measurements() {
        let mut f = WallFilter::new(params());
        // alternating +-10 mm around 1.0 m: the filter ends near 1.0 with small variance.
        for i in 0..200u64 {
            let z = 1.0 + if i % 2 == 0 { 0.01 } else { -0.01 };
            f.update(at_step(i), z, 1e-4);
        }
        let (w, var) = f.wall_m(Instant::from_secs_f64(10.0)).expect("initialised");
        assert!((w - 1.0).abs() < 0.003, "wall {w}");
        assert!(var < 2e-5, "variance {var}");
    }

    #[test]
    fn rejects_an_outlier_then_reacquires_after_consistent_disagreement() {
        let mut f = WallFilter::new(params());
        for i in 0..40u64 {
            f.update(at_step(i), 1.0, 1e-4);
        }
        assert!(matches!(f.update(at_step(40), 1.5, 1e-4), WallUpdate::Rejected { .. }));
        let (w, _) = f.wall_m(at_step(40)).expect("initialised");
        assert!((w - 1.0).abs() < 1e-9, "outlier moved the wall to {w}");
        let mut last = WallUpdate::Initialised;
        for i in 1..5u64 {
            last = f.update(at_step(40 + i), 1.5, 1e-4);
        }
        assert_eq!(last, WallUpdate::Reacquired);
        let (w, _) = f.wall_m(at_step(46)).expect("initialised");
        assert!((w - 1.5).abs() < 1e-9);
    }
}
