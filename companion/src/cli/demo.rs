//! `propsonar demo`: the paper's closed-loop tests in SITL, no hardware, no arguments needed.

use std::io::IsTerminal;
use std::path::PathBuf;

use super::CliError;
use propsonar_eval::demo::run_demo;

/// Closed-loop wall hold in SITL: square and sine tests, rangefinder/beam/channel, three runs each.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory for report.md, metrics.json, details.json and the PNG plots.
    #[arg(long, default_value = "propsonar-demo")]
    pub out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()))
        .max(1);
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(1000);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {percent:>3}% {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar
    });
    let summary = run_demo(&args.out, threads, |fraction, finished| {
        if let Some(bar) = &bar {
            bar.set_position((fraction * 1000.0) as u64);
            if !finished.is_empty() {
                bar.set_message(finished.to_string());
            }
        }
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
