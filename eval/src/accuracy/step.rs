//! The step test: the wall jumps from 0.3 m to 0.8 m; how long until the estimates are within
//! 20 mm of the new distance and stay there.

use propsonar_dsp::EstimatorConfig;
use propsonar_sim::Motion;

use super::parallel::par_map;
use super::run::run_estimator;
use super::scenes::{geometry, render, scene, seed};
use super::stats::TOLERANCE_M;

/// Distances and timing of the step (issue 3: 0.3 m -> 0.8 m).
pub const STEP_FROM_M: f64 = 0.3;
/// Distance after the step.
pub const STEP_TO_M: f64 = 0.8;
/// When the step happens (s): long enough for the averages to settle on the first distance.
pub const STEP_AT_S: f64 = 3.0;
/// Rendered length (s).
pub const STEP_DURATION_S: f64 = 7.0;

/// One run of the step test.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRun {
    /// Configuration label.
    pub config: String,
    /// Seed index.
    pub seed: usize,
    /// Time from the step until every later estimate is within 20 mm (None: never settles).
    pub settle_s: Option<f64>,
    /// (time_s, distance_m) of every estimate.
    pub trace: Vec<(f64, f64)>,
}

/// Settling time of `trace` after a step at `at_s` to `to_m`.
pub fn settling_time(trace: &[(f64, f64)], at_s: f64, to_m: f64) -> Option<f64> {
    let after: Vec<&(f64, f64)> = trace.iter().filter(|p| p.0 > at_s).collect();
    let last_bad = after.iter().rposition(|p| (p.1 - to_m).abs() > TOLERANCE_M);
    match last_bad {
        None => after.first().map(|p| p.0 - at_s),
        Some(i) if i + 1 < after.len() => Some(after[i + 1].0 - at_s),
        Some(_) => None,
    }
}

/// Runs every config on `seeds` renderings of the step with `source` under `condition`.
pub fn run_step(
    source: &str,
    condition: &str,
    configs: &[(String, EstimatorConfig)],
    seeds: usize,
    threads: usize,
) -> Result<Vec<StepRun>, String> {
    let motion = Motion::Step { from_m: STEP_FROM_M, to_m: STEP_TO_M, at_s: STEP_AT_S };
    let g = geometry();
    let jobs: Vec<usize> = (0..seeds).collect();
    let results = par_map(
        &jobs,
        threads,
        |&k| -> Result<Vec<StepRun>, String> {
            let [front, rear] =
                render(scene(source, condition)?, seed(&[900, k]), &motion, STEP_DURATION_S)
                    .map_err(|e| e.to_string())?;
            configs
                .iter()
                .map(|(label, config)| {
                    let run = run_estimator(&front, &rear, config, &g, None, |_| {})
                        .map_err(|e| e.to_string())?;
                    let trace: Vec<(f64, f64)> = run
                        .estimates
                        .iter()
                        .map(|e| (e.time_s, f64::from(e.estimate.distance_m)))
                        .collect();
                    Ok(StepRun {
                        config: label.clone(),
                        seed: k,
                        settle_s: settling_time(&trace, STEP_AT_S, STEP_TO_M),
                        trace,
                    })
                })
                .collect()
        },
        |_, _| {},
    );
    let mut out = Vec::new();
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_time_waits_for_the_last_outlier() {
        let tr = [(2.9, 0.3), (3.1, 0.5), (3.2, 0.79), (3.3, 0.9), (3.4, 0.81), (3.5, 0.8)];
        let t = settling_time(&tr, 3.0, 0.8).expect("settles");
        assert!((t - 0.4).abs() < 1e-9);
        assert_eq!(settling_time(&[(3.1, 0.8), (3.2, 0.7)], 3.0, 0.8), None);
        let t0 = settling_time(&[(3.1, 0.8)], 3.0, 0.8).expect("at once");
        assert!((t0 - 0.1).abs() < 1e-9);
    }
}
