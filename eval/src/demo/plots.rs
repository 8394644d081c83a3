//! The demo's figures, drawn with the shared plot module: position vs commanded distance and
//! estimates vs truth per feedback (seed 1), and delay-time heatmaps of the acoustic runs.

use std::path::Path;

use propsonar_dsp::Geometry;

use super::matrix::{DemoFeedback, DemoOutcome, DemoTest, SEEDS};
use crate::plot::charts::{draw_panels, Curve, Panel, PALETTE};
use crate::plot::heatmap::{draw_heatmap, DelayHeatmap, Overlay};
use crate::plot::PlotError;
use propsonar_control::ControlLaw;
use propsonar_sitl::world::WorldResult;

/// Sample rate of the simulated audio (the dsp default, 44.1 kHz).
const AUDIO_RATE_HZ: f64 = 44_100.0;

fn first_run(
    outcomes: &[DemoOutcome],
    test: DemoTest,
    feedback: DemoFeedback,
) -> Option<&WorldResult> {
    outcomes
        .iter()
        .find(|o| {
            o.job.test == test
                && o.job.feedback == feedback
                && o.job.law == ControlLaw::Tracking
                && o.job.seed == SEEDS[0]
        })
        .and_then(|o| o.result.as_ref().ok())
}

fn panel(title: String, y_desc: &str, x_max: f64, curves: Vec<Curve>) -> Panel {
    Panel {
        title,
        x_desc: "mission time (s)".into(),
        y_desc: y_desc.into(),
        x_range: (0.0, x_max),
        y_range: Some((80.0, 240.0)),
        curves,
        markers_x: Vec::new(),
        markers_y: Vec::new(),
    }
}

/// Writes every figure into `dir`; returns the file names written.
pub fn write_plots(dir: &Path, outcomes: &[DemoOutcome]) -> Result<Vec<String>, PlotError> {
    let mut written = Vec::new();
    for test in [DemoTest::Square, DemoTest::Sine] {
        let duration = test.mission().duration_s();
        let mut positions = Vec::new();
        let mut estimates = Vec::new();
        for f in DemoFeedback::ALL {
            let Some(r) = first_run(outcomes, test, f) else { continue };
            let rows = r.log.iter().filter(|x| x.time_s >= 0.0);
            let target: Vec<(f64, f64)> =
                rows.clone().map(|x| (x.time_s, x.target_m * 1e3)).collect();
            let truth: Vec<(f64, f64)> =
                rows.clone().filter_map(|x| Some((x.time_s, x.truth_m? * 1e3))).collect();
            let est: Vec<(f64, f64)> =
                rows.filter_map(|x| Some((x.time_s, x.estimate_m? * 1e3))).collect();
            let target_curve =
                Curve { label: "commanded".into(), points: target, color: PALETTE[2], width: 2 };
            let truth_curve =
                Curve { label: "true distance".into(), points: truth, color: PALETTE[0], width: 2 };
            positions.push(panel(
                format!("{} feedback", f.name()),
                "wall distance (mm)",
                duration,
                vec![target_curve.clone(), truth_curve.clone()],
            ));
            estimates.push(panel(
                format!("{} estimates", f.name()),
                "wall distance (mm)",
                duration,
                vec![
                    truth_curve,
                    Curve { label: "estimates".into(), points: est, color: PALETTE[3], width: 0 },
                ],
            ));
        }
        let figures = [
            (format!("{}.png", test.name()), "position vs commanded", &positions),
            (format!("estimates-{}.png", test.name()), "estimates vs truth", &estimates),
        ];
        for (name, what, panels) in figures {
            let title = format!("{} test: {what} (seed 1)", test.name());
            draw_panels(&dir.join(&name), &title, panels.len().max(1), 1, (1100, 300), panels)?;
            written.push(name);
        }
        for f in [DemoFeedback::Beam, DemoFeedback::Channel] {
            let Some(r) = first_run(outcomes, test, f) else { continue };
            if r.delay_series.is_empty() {
                continue;
            }
            let map = DelayHeatmap {
                frame_times_s: r.delay_series.iter().map(|x| x.0).collect(),
                sample_rate_hz: AUDIO_RATE_HZ,
                bins: r.delay_series.iter().map(|x| x.2.len()).min().unwrap_or(0),
                rows: r
                    .delay_series
                    .iter()
                    .map(|x| x.2.iter().map(|v| v.abs()).collect())
                    .collect(),
            };
            let geometry = Geometry::paper_vehicle();
            let overlay = Overlay {
                truth: r
                    .delay_series
                    .iter()
                    .map(|x| (x.0, f64::from(geometry.echo_delay_s(x.1 as f32))))
                    .collect(),
                estimates: r
                    .log
                    .iter()
                    .filter(|x| x.time_s >= 0.0)
                    .filter_map(|x| {
                        Some((x.time_s, f64::from(geometry.echo_delay_s(x.estimate_m? as f32))))
                    })
                    .collect(),
                // the zero-lag peak and its side lobes (~0.2 ms) are left out of the normalisation
                min_lag_s: 2.0e-4,
            };
            let name = format!("heatmap-{}-{}.png", test.name(), f.name());
            draw_heatmap(
                &dir.join(&name),
                &format!("{} test, {} feedback: delay series (seed 1)", test.name(), f.name()),
                &map,
                &overlay,
            )?;
            written.push(name);
        }
    }
    Ok(written)
}
