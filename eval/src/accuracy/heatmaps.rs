//! Delay-time heatmaps of a slow ramp through the whole range (0.05 -> 2.0 m): where the echo
//! fades into the background, and what the estimates do there.

use std::path::Path;

use propsonar_dsp::EstimatorConfig;
use propsonar_sim::Motion;

use super::run::run_estimator;
use super::scenes::{geometry, render, scene, seed};
use super::stats::TOLERANCE_M;
use crate::plot::heatmap::{draw_heatmap, Overlay};

/// The ramp: 0.05 m to 2.0 m over this many seconds (0.1 m/s, slow enough for any tracker).
pub const RAMP_DURATION_S: f64 = 19.5;
/// Ramp ends (m).
pub const RAMP_FROM_M: f64 = 0.05;
/// Ramp end (m).
pub const RAMP_TO_M: f64 = 2.0;
/// Heatmap lag range: the echo lag of this distance.
const HEATMAP_MAX_M: f32 = 2.2;

/// Share of estimates within 20 mm of the moving wall on the ramp for (`source`, `condition`),
/// counting estimates after 1 s (the averages filling up) while the wall is nearer than
/// `max_distance_m`: how well `config` follows a wall moving at 0.1 m/s.
pub fn ramp_share(
    source: &str,
    condition: &str,
    config: &EstimatorConfig,
    max_distance_m: f64,
) -> Result<f64, String> {
    let motion = Motion::Ramp { from_m: RAMP_FROM_M, to_m: RAMP_TO_M, duration_s: RAMP_DURATION_S };
    let [front, rear] =
        render(scene(source, condition)?, seed(&[700]), &motion, RAMP_DURATION_S + 0.5)
            .map_err(|e| e.to_string())?;
    let run = run_estimator(&front, &rear, config, &geometry(), None, |_| {})
        .map_err(|e| e.to_string())?;
    let (mut good, mut total) = (0usize, 0usize);
    for e in &run.estimates {
        let truth = motion.distance_m(e.time_s);
        if e.time_s < 1.0 || truth > max_distance_m {
            continue;
        }
        total += 1;
        good += usize::from((f64::from(e.estimate.distance_m) - truth).abs() <= TOLERANCE_M);
    }
    Ok(good as f64 / total.max(1) as f64)
}

/// Renders the ramp for (`source`, `condition`) once and draws one heatmap per config into
/// `dir/eval-heatmap-<condition>-<label>.png`; returns the file names.
pub fn ramp_heatmaps(
    dir: &Path,
    source: &str,
    condition: &str,
    configs: &[(String, EstimatorConfig)],
) -> Result<Vec<String>, String> {
    let motion = Motion::Ramp { from_m: RAMP_FROM_M, to_m: RAMP_TO_M, duration_s: RAMP_DURATION_S };
    let [front, rear] =
        render(scene(source, condition)?, seed(&[700]), &motion, RAMP_DURATION_S + 0.5)
            .map_err(|e| e.to_string())?;
    let g = geometry();
    let mut names = Vec::new();
    for (label, config) in configs {
        let bins = (g.echo_delay_s(HEATMAP_MAX_M) * config.sample_rate_hz).ceil() as usize;
        let run = run_estimator(&front, &rear, config, &g, Some(bins), |_| {})
            .map_err(|e| e.to_string())?;
        let overlay = Overlay {
            estimates: run.delay_points(),
            truth: (0..=200)
                .map(|i| {
                    let t = i as f64 * (RAMP_DURATION_S + 0.5) / 200.0;
                    (t, f64::from(g.echo_delay_s(motion.distance_m(t) as f32)))
                })
                .collect(),
            min_lag_s: f64::from(g.echo_delay_s(config.min_distance_m)),
        };
        let name = format!("eval-heatmap-{condition}-{}.png", label.replace('/', "-"));
        let title = format!(
            "{label}, {source} props, {condition}: wall ramps {RAMP_FROM_M} -> {RAMP_TO_M} m (red = true lag, dots = estimates)"
        );
        draw_heatmap(&dir.join(&name), &title, run.heatmap.as_ref().ok_or("no heatmap")?, &overlay)
            .map_err(|e| e.to_string())?;
        names.push(name);
    }
    Ok(names)
}
