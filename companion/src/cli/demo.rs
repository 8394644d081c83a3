//! `propsonar demo`: the paper's closed-loop tests in SITL, no hardware, no arguments needed.

use std::path::PathBuf;

use super::{parse_threads, progress_bar, show_progress, CliError, MAX_THREADS};
use propsonar_eval::demo::run_demo;

/// Closed-loop wall hold in SITL: square and sine tests, rangefinder/beam/channel, three runs each.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory for report.md, metrics.json, details.json and the PNG plots.
    #[arg(long, default_value = "propsonar-demo")]
    pub out: PathBuf,
    /// Worker threads, 1 to 256 (default: one per core).
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(2, |n| n.get()).min(MAX_THREADS)
    });
    // An unusable output directory is bad input, found before minutes of simulation.
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::input(format!("--out {}: {e}", args.out.display())))?;
    let bar = progress_bar();
    let summary = run_demo(&args.out, threads, |fraction, finished| {
        show_progress(bar.as_ref(), fraction, finished);
    })
    .map_err(|e| CliError::Runtime(e.into()))?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    println!("{}", summary.report_md);
    eprintln!("demo: {:.0} s, outputs in {}", summary.elapsed_s, summary.out_dir.display());
    if !summary.failed_runs.is_empty() {
        return Err(CliError::Runtime(anyhow::anyhow!(
            "{} runs failed: {}",
            summary.failed_runs.len(),
            summary.failed_runs.join("; ")
        )));
    }
    Ok(())
}
