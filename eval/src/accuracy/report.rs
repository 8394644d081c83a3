//! Markdown tables and target checks for `docs/results/eval-report.md`, and the error-vs-distance
//! and step-response figures.

use std::fmt::Write as _;
use std::path::Path;

use super::matrix::{MatrixRow, Reach};
use super::paper_figure::PaperCase;
use super::stats::TOLERANCE_M;
use super::step::StepRun;
use crate::plot::charts::{draw_panels, Curve, Panel, PALETTE};
use crate::plot::PlotError;

/// "2.00 m", or "< 0.05 m" for a reach of 0.
pub fn fmt_reach(r: f64) -> String {
    if r <= 0.0 {
        "< 0.05 m".into()
    } else {
        format!("{r:.2} m")
    }
}

/// Reach table: rows = (source, condition), columns = configs.
pub fn reach_table(
    reaches: &[Reach],
    sources: &[&str],
    conditions: &[&str],
    configs: &[String],
) -> String {
    let mut s = format!(
        "| source | condition | {} |\n|---|---|{}\n",
        configs.join(" | "),
        "---|".repeat(configs.len())
    );
    for src in sources {
        for c in conditions {
            let cells: Vec<String> = configs
                .iter()
                .map(|cfg| {
                    reaches
                        .iter()
                        .find(|r| r.source == *src && r.condition == *c && r.config == *cfg)
                        .map_or("-".into(), |r| fmt_reach(r.reach_m))
                })
                .collect();
            let _ = writeln!(s, "| {src} | {c} | {} |", cells.join(" | "));
        }
    }
    s
}

/// Per-distance table for one (source, condition): share within 20 mm and p90 per config.
pub fn distance_table(
    rows: &[MatrixRow],
    source: &str,
    condition: &str,
    configs: &[String],
) -> String {
    let mut s = format!(
        "| d (m) | {} |\n|---|{}\n",
        configs
            .iter()
            .map(|c| format!("{c} within 20 mm / median / p90 (mm)"))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(configs.len())
    );
    let mut ds: Vec<f64> = rows
        .iter()
        .filter(|r| r.source == source && r.condition == condition)
        .map(|r| r.distance_m)
        .collect();
    ds.dedup();
    for d in ds {
        let cells: Vec<String> = configs
            .iter()
            .map(|cfg| {
                rows.iter()
                    .find(|r| {
                        r.source == source
                            && r.condition == condition
                            && r.config == *cfg
                            && r.distance_m == d
                    })
                    .map_or("-".into(), |r| {
                        format!(
                            "{:.0} % / {:.0} / {:.0}",
                            r.stats.within * 100.0,
                            r.stats.median_m * 1e3,
                            r.stats.p90_m * 1e3
                        )
                    })
            })
            .collect();
        let _ = writeln!(s, "| {d:.3} | {} |", cells.join(" | "));
    }
    s
}

/// Error-vs-distance figure for one source: one panel per condition, share within 20 mm (top row
/// of each pair) as curves per config.
pub fn draw_distance_figure(
    path: &Path,
    rows: &[MatrixRow],
    source: &str,
    conditions: &[&str],
    configs: &[String],
    p90: bool,
) -> Result<(), PlotError> {
    let dmax = rows.iter().map(|r| r.distance_m).fold(0.0, f64::max) * 1.05;
    let panels: Vec<Panel> = conditions
        .iter()
        .map(|c| Panel {
            title: format!("{source} props, {c}"),
            x_desc: "wall distance (m)".into(),
            y_desc: if p90 { "p90 |error| (mm)".into() } else { "within 20 mm (%)".into() },
            x_range: (0.0, dmax),
            y_range: Some(if p90 { (0.0, 200.0) } else { (0.0, 102.0) }),
            curves: configs
                .iter()
                .enumerate()
                .map(|(i, cfg)| Curve {
                    label: cfg.clone(),
                    points: rows
                        .iter()
                        .filter(|r| r.source == source && r.condition == *c && r.config == *cfg)
                        .map(|r| {
                            (
                                r.distance_m,
                                if p90 { r.stats.p90_m * 1e3 } else { r.stats.within * 100.0 },
                            )
                        })
                        .collect(),
                    color: PALETTE[i % PALETTE.len()],
                    width: 2,
                })
                .collect(),
            markers_x: vec![],
            markers_y: vec![if p90 { TOLERANCE_M * 1e3 } else { 90.0 }],
        })
        .collect();
    let cols = 2;
    let rows_n = panels.len().div_ceil(cols);
    let what = if p90 {
        "p90 |error| vs distance (dashed: 20 mm)"
    } else {
        "share of estimates within 20 mm vs distance (dashed: 90 %)"
    };
    draw_panels(
        path,
        &format!("Distance test, {source} propeller noise: {what}"),
        rows_n,
        cols,
        (640, 300),
        &panels,
    )
}

/// Step-response figure: one panel per config (first seed), estimates vs time with the truth.
pub fn draw_step_figure(
    path: &Path,
    runs: &[StepRun],
    at_s: f64,
    from_m: f64,
    to_m: f64,
    title: &str,
) -> Result<(), PlotError> {
    let mut configs: Vec<&str> = Vec::new();
    for r in runs {
        if !configs.contains(&r.config.as_str()) {
            configs.push(&r.config);
        }
    }
    let panels: Vec<Panel> = configs
        .iter()
        .map(|cfg| {
            let run = runs.iter().find(|r| r.config == *cfg && r.seed == 0);
            let t_end = run.and_then(|r| r.trace.last()).map_or(at_s * 2.0, |p| p.0);
            Panel {
                title: format!(
                    "{cfg}: {}",
                    run.and_then(|r| r.settle_s)
                        .map_or("does not settle".into(), |s| format!("settles in {s:.2} s"))
                ),
                x_desc: "time (s)".into(),
                y_desc: "distance (m)".into(),
                x_range: (0.0, t_end),
                y_range: Some((0.0, (to_m * 1.6).max(1.0))),
                curves: vec![
                    Curve {
                        label: "truth".into(),
                        points: vec![(0.0, from_m), (at_s, from_m), (at_s, to_m), (t_end, to_m)],
                        color: PALETTE[3],
                        width: 2,
                    },
                    Curve {
                        label: "estimates".into(),
                        points: run.map(|r| r.trace.clone()).unwrap_or_default(),
                        color: PALETTE[0],
                        width: 0,
                    },
                ],
                markers_x: vec![at_s],
                markers_y: vec![],
            }
        })
        .collect();
    let cols = 2;
    draw_panels(path, title, panels.len().div_ceil(cols), cols, (640, 300), &panels)
}

/// Table of the paper-figure numbers.
pub fn paper_table(cases: &[PaperCase]) -> String {
    let mut s = String::from("| sources | method | true echo lags (ms) | envelope peak at (ms) | peak | peak / median |\n|---|---|---|---|---|---|\n");
    for c in cases {
        let lags: Vec<String> =
            c.expected_lags_s.iter().map(|l| format!("{:.3}", l * 1e3)).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} | {:.3e} | {:.1} |",
            c.sources,
            c.method,
            lags.join(", "),
            c.peak_lag_s * 1e3,
            c.peak,
            c.peak_to_median
        );
    }
    s
}
