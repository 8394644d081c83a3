//! The paper's closed-loop metrics (Sharma et al., Tables II and III), computed from a run's log on
//! the reference distance (truth in simulation, else the rangefinder), in millimetres and seconds.
//!
//! Definitions (e = reference distance - target distance, per control tick):
//! - Square test, per step window (a stretch of constant target that starts with a level change
//!   from `from` to `to`, see `Mission::step_windows`):
//!   - rise time: t90 - t10, where t10 / t90 are the first times after the step at which the
//!     reference has covered 10 % / 90 % of (to - from); a window that never reaches 90 % counts as
//!     its whole length (pessimistic, and counted in `steps_not_risen`).
//!   - overshoot %: the largest excursion past `to` in the direction of the step, within the
//!     window, as a percentage of |to - from|; 0 when it never passes `to`.
//!   - steady state: the second half of the window (its first half is the transient: the paper's
//!     3.8-6.1 s rise times fit well inside 10 s).
//!   - reported: ss_error = mean |e| over all steady-state samples, ss_std = standard deviation
//!     of |e| over the same samples, rise time and overshoot = means over the windows.
//! - Sine test, over the sine segments' samples: avg_error = mean |e|, std = standard deviation of
//!   |e|, max_error = max |e|. (The paper's Table III numbers fit the std of |e|: for a lagging sine
//!   mean|e| = 0.64 A and std|e| = 0.31 A, ratio 0.48; the paper's rangefinder row has 4.0 / 8.4.)

use serde::{Deserialize, Serialize};

use super::log::LogRow;
use super::segments::Mission;

/// Fraction of each step window treated as transient before the steady state.
pub const TRANSIENT_FRACTION: f64 = 0.5;

/// Square-wave metrics (paper Table II).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SquareMetrics {
    pub ss_error_mm: f64,
    pub ss_std_mm: f64,
    pub rise_time_s: f64,
    pub overshoot_pct: f64,
    /// Step windows measured.
    pub steps: usize,
    /// Windows in which the reference never covered 90 % of the step.
    pub steps_not_risen: usize,
}

/// Sine-wave metrics (paper Table III).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SineMetrics {
    pub avg_error_mm: f64,
    pub std_mm: f64,
    pub max_error_mm: f64,
}

/// All metrics of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionMetrics {
    pub square: Option<SquareMetrics>,
    pub sine: Option<SineMetrics>,
    /// Smallest reference distance seen while the mission ran (m).
    pub min_distance_m: Option<f64>,
    /// Smallest commanded distance in any setpoint (m).
    pub min_commanded_distance_m: Option<f64>,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Square-wave metrics over the mission's step windows; `None` without step windows or samples.
pub fn square_metrics(mission: &Mission, rows: &[LogRow]) -> Option<SquareMetrics> {
    let windows = mission.step_windows();
    if windows.is_empty() {
        return None;
    }
    let mut ss_abs = Vec::new();
    let mut rises = Vec::new();
    let mut overshoots = Vec::new();
    let mut not_risen = 0;
    for w in &windows {
        let samples: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.time_s >= w.start_s && r.time_s < w.end_s)
            .filter_map(|r| r.reference_m().map(|d| (r.time_s, d)))
            .collect();
        if samples.is_empty() {
            continue;
        }
        let span = w.to_m - w.from_m;
        let progress = |d: f64| (d - w.from_m) / span; // 0 at from, 1 at to
        let t10 = samples.iter().find(|&&(_, d)| progress(d) >= 0.1).map(|s| s.0);
        let t90 = samples.iter().find(|&&(_, d)| progress(d) >= 0.9).map(|s| s.0);
        match (t10, t90) {
            (Some(a), Some(b)) => rises.push(b - a),
            _ => {
                not_risen += 1;
                rises.push(w.end_s - w.start_s);
            }
        }
        let peak = samples.iter().map(|&(_, d)| progress(d)).fold(f64::NEG_INFINITY, f64::max);
        overshoots.push(((peak - 1.0) * 100.0).max(0.0));
        let ss_start = w.start_s + TRANSIENT_FRACTION * (w.end_s - w.start_s);
        ss_abs.extend(samples.iter().filter(|s| s.0 >= ss_start).map(|&(_, d)| (d - w.to_m).abs()));
    }
    if rises.is_empty() {
        return None;
    }
    let (ss_error, ss_std) = mean_std(&ss_abs);
    Some(SquareMetrics {
        ss_error_mm: ss_error * 1e3,
        ss_std_mm: ss_std * 1e3,
        rise_time_s: mean_std(&rises).0,
        overshoot_pct: mean_std(&overshoots).0,
        steps: rises.len(),
        steps_not_risen: not_risen,
    })
}

/// Sine-wave metrics over the mission's sine segments; `None` without sine samples.
pub fn sine_metrics(mission: &Mission, rows: &[LogRow]) -> Option<SineMetrics> {
    let windows = mission.sine_windows();
    let errors: Vec<f64> = rows
        .iter()
        .filter(|r| windows.iter().any(|&(a, b)| r.time_s >= a && r.time_s < b))
        .filter_map(|r| r.reference_m().map(|d| (d - r.target_m).abs()))
        .collect();
    if errors.is_empty() {
        return None;
    }
    let (avg, std) = mean_std(&errors);
    let max = errors.iter().copied().fold(0.0, f64::max);
    Some(SineMetrics { avg_error_mm: avg * 1e3, std_mm: std * 1e3, max_error_mm: max * 1e3 })
}

/// Every metric of a run.
pub fn mission_metrics(mission: &Mission, rows: &[LogRow]) -> MissionMetrics {
    let during = |r: &&LogRow| r.time_s >= 0.0;
    let min_of = |xs: &mut dyn Iterator<Item = f64>| {
        xs.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))))
    };
    MissionMetrics {
        square: square_metrics(mission, rows),
        sine: sine_metrics(mission, rows),
        min_distance_m: min_of(&mut rows.iter().filter(during).filter_map(LogRow::reference_m)),
        min_commanded_distance_m: min_of(&mut rows.iter().filter_map(|r| r.commanded_distance_m)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, target: f64, truth: f64) -> LogRow {
        LogRow {
            time_s: t,
            target_m: target,
            estimate_m: None,
            quality: None,
            truth_m: Some(truth),
            rangefinder_m: None,
            setpoint_forward: None,
            commanded_distance_m: None,
            mode: "active".into(),
        }
    }

    /// A synthetic square run: a linear ramp of `ramp_s` after each step, overshooting by
    /// `overshoot` of the step, then a constant `bias_m` off target.
    fn square_run(ramp_s: f64, overshoot: f64, bias_m: f64) -> Vec<LogRow> {
        let m = Mission::paper_square();
        let mut rows = Vec::new();
        for w in m.step_windows() {
            let mut t = w.start_s;
            while t < w.end_s {
                let f = ((t - w.start_s) / ramp_s).min(1.0);
                let mut d = w.from_m + (w.to_m - w.from_m) * f;
                if t - w.start_s >= ramp_s && t - w.start_s < ramp_s + 1.0 {
                    d = w.to_m + (w.to_m - w.from_m) * overshoot;
                } else if t - w.start_s >= ramp_s + 1.0 {
                    d = w.to_m + bias_m;
                }
                rows.push(row(t, w.to_m, d));
                t += 0.01;
            }
        }
        rows
    }

    #[test]
    fn square_metrics_follow_their_definitions() {
        let m = Mission::paper_square();
        let s = square_metrics(&m, &square_run(5.0, 0.25, 0.003)).expect("metrics");
        // linear ramp over 5 s: 10 % -> 90 % takes 0.8 * 5 = 4 s
        assert!((s.rise_time_s - 4.0).abs() < 0.02, "rise {}", s.rise_time_s);
        assert!((s.overshoot_pct - 25.0).abs() < 1e-6, "overshoot {}", s.overshoot_pct);
        assert!((s.ss_error_mm - 3.0).abs() < 1e-6, "ss {}", s.ss_error_mm);
        assert!(s.ss_std_mm < 1e-6);
        assert_eq!((s.steps, s.steps_not_risen), (5, 0));
    }

    #[test]
    fn a_step_that_never_rises_counts_as_its_window() {
        let m = Mission::paper_square();
        let rows: Vec<LogRow> = (0..10_000).map(|i| row(f64::from(i) * 0.01, 0.12, 0.2)).collect();
        let s = square_metrics(&m, &rows).expect("metrics");
        // the three steps down to 120 mm never rise (20 s each); the two up to 200 mm are "risen"
        // from their first sample (0 s): mean (3 * 20 + 2 * 0) / 5 = 12 s.
        assert_eq!(s.steps_not_risen, 3);
        assert!((s.rise_time_s - 12.0).abs() < 1e-9, "rise {}", s.rise_time_s);
    }

    #[test]
    fn sine_metrics_of_a_lagging_sine() {
        let m = Mission::paper_sine();
        // truth lags the target by a quarter of a radian: |e| = 2 A sin(phi/2) |cos(...)|
        let (a, phi) = (0.035, 0.25_f64);
        let rows: Vec<LogRow> = (0..8000)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let w = std::f64::consts::TAU / 20.0;
                row(t, 0.175 + a * (w * t).sin(), 0.175 + a * (w * t - phi).sin())
            })
            .collect();
        let s = sine_metrics(&m, &rows).expect("metrics");
        let amp_mm = 2.0 * a * (phi / 2.0).sin() * 1e3;
        assert!((s.max_error_mm - amp_mm).abs() < 0.01, "max {}", s.max_error_mm);
        assert!((s.avg_error_mm - amp_mm * 2.0 / std::f64::consts::PI).abs() < 0.01);
        let std_expected = amp_mm * (0.5 - 4.0 / std::f64::consts::PI.powi(2)).sqrt();
        assert!((s.std_mm - std_expected).abs() < 0.01, "std {}", s.std_mm);
    }
}
