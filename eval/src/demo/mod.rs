//! `propsonar demo`: the paper's closed-loop square and sine tests in SITL with rangefinder, beam
//! and channel feedback, three seeded runs each, run in parallel on a virtual clock; then the
//! paper-layout tables, metrics.json, report.md and PNG plots.

pub mod matrix;
pub mod plots;
pub mod report;

pub use matrix::{run_matrix, DemoFeedback, DemoJob, DemoOutcome, DemoTest};

use std::path::{Path, PathBuf};

/// Writing the demo's outputs failed.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    #[error("metrics.json: {0}")]
    Json(#[from] serde_json::Error),
}

/// What `run_demo` produced.
#[derive(Debug)]
pub struct DemoSummary {
    pub out_dir: PathBuf,
    pub elapsed_s: f64,
    pub metrics: report::MetricsJson,
    pub report_md: String,
    pub failed_runs: Vec<String>,
}

fn write(path: &Path, text: &str) -> Result<(), DemoError> {
    std::fs::write(path, text)
        .map_err(|source| DemoError::Write { path: path.display().to_string(), source })
}

/// Runs the whole demo matrix on `threads` threads and writes report.md, metrics.json,
/// details.json and the PNG plots into `out_dir`.
pub fn run_demo(
    out_dir: &Path,
    threads: usize,
    progress: impl FnMut(f64, &str),
) -> Result<DemoSummary, DemoError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|source| DemoError::Write { path: out_dir.display().to_string(), source })?;
    let t0 = std::time::Instant::now();
    let outcomes = run_matrix(matrix::demo_jobs(), threads, progress);
    let elapsed_s = t0.elapsed().as_secs_f64();
    let metrics = report::metrics_json(&outcomes);
    write(&out_dir.join("metrics.json"), &serde_json::to_string_pretty(&metrics)?)?;
    write(
        &out_dir.join("details.json"),
        &serde_json::to_string_pretty(&report::run_records(&outcomes))?,
    )?;
    plots::write_plots(out_dir, &outcomes)?;
    let report_md = report::report_markdown(&outcomes, elapsed_s, threads);
    write(&out_dir.join("report.md"), &report_md)?;
    let failed_runs = outcomes
        .iter()
        .filter_map(|o| o.result.as_ref().err().map(|e| format!("{}: {e}", o.job.label())))
        .collect();
    Ok(DemoSummary { out_dir: out_dir.to_path_buf(), elapsed_s, metrics, report_md, failed_runs })
}
