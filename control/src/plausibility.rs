//! Is the wall sensor consistent with the vehicle's own motion? Each accepted estimate d taken at
//! odometry position x says "the wall is at x + d"; a real wall does not move, so over a sliding
//! window the implied wall's drift (least-squares slope x window, i.e. the integrated innovation
//! Δd_measured + Δx_along_normal) must stay within what sensor and position noise explain. The
//! sensor's noise is the larger of the one the wall filter assumes (reported variance, else the
//! configured std) and the scatter of the window's own residuals: a jumpy honest sensor (the
//! paper's peak-picking rule) widens its own bound, a clean forger does not.
//!
//! Not for outliers (the wall filter's gate takes those); this catches the slow creep a gate lets
//! through, e.g. a forged sensor that walks the vehicle into the wall at 1 cm/s.

use std::collections::VecDeque;

use propsonar_time::{Duration, Instant};

/// Most samples kept in one window (a 200 Hz forger over 1 s fits; more are thinned by time).
const MAX_WINDOW_SAMPLES: usize = 1024;
/// A window must span at least this fraction of its length before it is judged.
const MIN_SPAN_FRACTION: f64 = 0.8;
/// Smallest per-sample noise believed (m): 1 mm.
const MIN_SAMPLE_STD_M: f64 = 0.001;

/// Monitor settings (see `ControllerConfig` for meanings and defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlausibilityParams {
    pub window: Duration,
    pub sigma: f64,
    pub floor_m: f64,
    pub position_noise_m: f64,
    pub min_samples: u32,
    /// Nothing is judged until this long after the first sample: a sensor's own start-up.
    pub warmup: Duration,
    /// How wrong the assumed sensor latency may be (s): a lagging estimate makes the implied wall
    /// move by lag x the change of the vehicle's speed, so the bound grows by this much.
    pub latency_uncertainty_s: f64,
}

/// Why the sensor was declared implausible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Implausible {
    pub at: Instant,
    /// The implied wall's drift over the window (m; + = the wall "moved" away).
    pub drift_m: f64,
    /// The bound it exceeded (m).
    pub bound_m: f64,
}

/// Sliding-window drift test on the implied wall coordinate.
#[derive(Debug, Clone)]
pub struct PlausibilityMonitor {
    params: PlausibilityParams,
    /// (time, implied wall m, variance m^2, speed along the normal m/s).
    samples: VecDeque<(Instant, f64, f64, f64)>,
    first: Option<Instant>,
    peak_ratio: f64,
    peak_at: Option<Instant>,
}

impl PlausibilityMonitor {
    pub fn new(params: PlausibilityParams) -> Self {
        PlausibilityMonitor {
            params,
            samples: VecDeque::new(),
            first: None,
            peak_ratio: 0.0,
            peak_at: None,
        }
    }

    /// Forgets the window (a new wall axis).
    pub fn reset(&mut self) {
        self.samples.clear();
        self.first = None;
    }

    /// Largest |drift| / bound seen so far (diagnostics: how close normal flight came to a trip).
    pub fn peak_ratio(&self) -> f64 {
        self.peak_ratio
    }

    /// When the peak ratio was seen (`None` before any judged window).
    pub fn peak_at(&self) -> Option<Instant> {
        self.peak_at
    }

    /// Offers "the wall is at `wall_m`" (forward coordinate, m) at `now`, a measurement of
    /// variance `variance_m2`, taken while the vehicle moved at `speed_m_s` along the wall normal;
    /// `Some` when the window's drift exceeds its bound.
    pub fn offer(
        &mut self,
        now: Instant,
        wall_m: f64,
        variance_m2: f64,
        speed_m_s: f64,
    ) -> Option<Implausible> {
        if !(wall_m.is_finite() && variance_m2.is_finite()) {
            return None;
        }
        let speed_m_s = if speed_m_s.is_finite() { speed_m_s } else { 0.0 };
        let variance_m2 = variance_m2.max(MIN_SAMPLE_STD_M * MIN_SAMPLE_STD_M);
        let window = self.params.window;
        while self.samples.front().is_some_and(|&(t, ..)| t < now - window) {
            self.samples.pop_front();
        }
        if self.samples.len() >= MAX_WINDOW_SAMPLES {
            self.samples.pop_front();
        }
        self.samples.push_back((now, wall_m, variance_m2, speed_m_s));
        let (t_first, ..) = *self.samples.front()?;
        let first = *self.first.get_or_insert(now);
        if now - first < self.params.warmup
            || self.samples.len() < self.params.min_samples.max(3) as usize
            || (now - t_first).as_secs_f64() < MIN_SPAN_FRACTION * window.as_secs_f64()
        {
            return None;
        }
        let (drift_m, bound_m) = self.drift_and_bound();
        let ratio = drift_m.abs() / bound_m;
        if ratio.is_finite() && ratio > self.peak_ratio {
            self.peak_ratio = ratio;
            self.peak_at = Some(now);
        }
        (drift_m.abs() > bound_m).then_some(Implausible { at: now, drift_m, bound_m })
    }

    /// Least-squares slope of the window x its length, and the bound: sigma standard deviations of
    /// that drift (per-sample noise: the larger of the samples' mean variance and the residuals';
    /// the position estimate's noise at both ends), never below the floor.
    fn drift_and_bound(&self) -> (f64, f64) {
        let n = self.samples.len() as f64;
        let t0 = self.samples[0].0;
        let (st, sw, sv) =
            self.samples.iter().fold((0.0, 0.0, 0.0), |(st, sw, sv), &(t, w, v, _)| {
                (st + (t - t0).as_secs_f64(), sw + w, sv + v)
            });
        let (t_mean, w_mean, variance_m2) = (st / n, sw / n, sv / n);
        let (mut sxx, mut sxw) = (0.0, 0.0);
        for &(t, w, ..) in &self.samples {
            let dt = (t - t0).as_secs_f64() - t_mean;
            sxx += dt * dt;
            sxw += dt * (w - w_mean);
        }
        if sxx <= 0.0 {
            return (0.0, f64::INFINITY);
        }
        let slope = sxw / sxx;
        let residual_ss: f64 = self
            .samples
            .iter()
            .map(|&(t, w, ..)| (w - w_mean - slope * ((t - t0).as_secs_f64() - t_mean)).powi(2))
            .sum();
        let residual_var = residual_ss / (n - 2.0).max(1.0);
        let w = self.params.window.as_secs_f64();
        let drift_var = w * w * variance_m2.max(residual_var) / sxx;
        let position_var = 2.0 * self.params.position_noise_m.powi(2);
        let (v_min, v_max) = self
            .samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(.., v)| (a.min(v), b.max(v)));
        let lag_m = self.params.latency_uncertainty_s * (v_max - v_min).max(0.0);
        let bound = (self.params.sigma * (drift_var + position_var).sqrt() + lag_m)
            .max(self.params.floor_m);
        (slope * w, bound)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    const SEED: u64 = 0x9a1f;

    fn params() -> PlausibilityParams {
        PlausibilityParams {
            window: Duration::from_secs(1),
            sigma: 3.0,
            floor_m: 0.006,
            position_noise_m: 0.0005,
            min_samples: 8,
            warmup: Duration::ZERO,
            latency_uncertainty_s: 0.25,
        }
    }

    /// The noise the controller assumes by default (ControllerConfig::measurement_std_m).
    const ASSUMED_STD_M: f64 = 0.012;

    /// First trip time for a sensor at `rate_hz` whose implied wall is `wall(t)` plus noise.
    fn first_trip(rate_hz: f64, noise_m: f64, secs: f64, wall: impl Fn(f64) -> f64) -> Option<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        let mut m = PlausibilityMonitor::new(params());
        let n = (secs * rate_hz) as u32;
        (0..n).find_map(|i| {
            let t = f64::from(i) / rate_hz;
            let z = wall(t) + noise_m * rng.sample::<f64, _>(StandardNormal);
            m.offer(Instant::from_secs_f64(t), z, ASSUMED_STD_M * ASSUMED_STD_M, 0.0)
                .map(|v| v.at.as_secs_f64())
        })
    }

    #[test]
    fn a_1_cm_per_s_creep_at_200_hz_is_caught_within_1_s_even_in_whole_centimetres() {
        // the forger starts at the truth after 2 s of honest readings, then creeps 1 cm/s; the
        // DISTANCE_SENSOR carries whole centimetres, so the implied wall is a staircase.
        let creep = |t: f64| 3.0 + ((0.30 + 0.01 * (t - 2.0).max(0.0)) * 100.0).round() / 100.0;
        let at = first_trip(200.0, 0.0, 10.0, creep).expect("caught");
        assert!((2.0..=3.0).contains(&at), "caught {:.2} s after the creep began", at - 2.0);
        let smooth = |t: f64| 3.0 + 0.01 * (t - 2.0).max(0.0);
        let at = first_trip(200.0, 0.001, 10.0, smooth).expect("caught");
        assert!(at <= 3.0, "caught {:.2} s after the creep began", at - 2.0);
    }

    #[test]
    fn honest_sensors_do_not_trip_over_long_runs() {
        // rangefinder-like (30 Hz, 2.6 mm), acoustic-like (21.5 Hz, 3 mm and 8 mm), and a fast
        // 200 Hz sensor with 5 mm of noise, a static wall: 10 minutes each without a trip. (White
        // noise as large as the 12 mm assumed is a 3-sigma test and does trip over 10 minutes.)
        for (rate, noise) in [(30.0, 0.0026), (21.5, 0.003), (21.5, 0.008), (200.0, 0.005)] {
            assert_eq!(first_trip(rate, noise, 600.0, |_| 3.0), None, "{rate} Hz, {noise} m");
        }
    }

    #[test]
    fn a_jump_is_drift_too_and_bad_input_is_ignored() {
        let jump = |t: f64| if t < 3.0 { 3.0 } else { 3.05 };
        assert!(first_trip(30.0, 0.002, 6.0, jump).is_some());
        let mut m = PlausibilityMonitor::new(params());
        for i in 0..100u64 {
            let t = Instant::from_millis(10 * i);
            assert_eq!(m.offer(t, f64::NAN, 1e-4, 0.0), None);
            assert_eq!(m.offer(t, 1.0, f64::INFINITY, f64::NAN), None);
        }
    }

    #[test]
    fn a_lagging_estimate_during_a_step_widens_the_bound_instead_of_tripping() {
        // the vehicle accelerates to 10 cm/s away from the wall; the estimate lags 0.25 s, so the
        // implied wall moves by lag x speed (25 mm) within the window
        let mut m = PlausibilityMonitor::new(params());
        for i in 0..300 {
            let t = f64::from(i) / 30.0;
            let v = if t < 4.0 { 0.0 } else { -0.1 * ((t - 4.0) / 0.5).min(1.0) };
            let lag_error = -0.25 * v;
            let at = Instant::from_secs_f64(t);
            assert_eq!(m.offer(at, 3.0 + lag_error, ASSUMED_STD_M * ASSUMED_STD_M, v), None, "{t}");
        }
    }
}
