//! The `propsonar` command line: one module per subcommand, and the error type that maps to exit codes.
//!
//! Contract (DESIGN.md): exit 0 on success, 2 on bad usage or bad input with a one-line error naming
//! the problem, 1 on a runtime failure.

pub mod array;
pub mod demo;
pub mod estimate;
pub mod eval;
pub mod listen;
pub mod manual;
pub mod mission;
pub mod pipeline;
pub mod run;
pub mod simulate;
pub mod sitl;
mod web;

use propsonar_router::link::LinkSpec;
use std::ffi::OsStr;
use std::io::IsTerminal;
use std::process::ExitCode;

/// Most worker threads a `--threads` flag accepts: far above any core count this runs on, low
/// enough that a typo cannot ask the OS for a million threads.
pub const MAX_THREADS: usize = 256;

/// What a subcommand can fail with; decides the exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad usage or bad input (file, config, link spec): exit code 2.
    #[error("{0:#}")]
    Input(anyhow::Error),
    /// Anything else that went wrong while running: exit code 1.
    #[error("{0:#}")]
    Runtime(anyhow::Error),
}

impl CliError {
    /// Bad input, with a message naming the problem.
    pub fn input(msg: impl std::fmt::Display) -> Self {
        CliError::Input(anyhow::anyhow!("{msg}"))
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Input(_) => ExitCode::from(2),
            CliError::Runtime(_) => ExitCode::from(1),
        }
    }
}

/// Extension to tag any error as bad input (exit 2) with context.
pub trait InputContext<T> {
    /// Wraps the error as [`CliError::Input`], prefixed with `what`.
    fn input_context(self, what: impl std::fmt::Display) -> Result<T, CliError>;
}

impl<T, E: Into<anyhow::Error>> InputContext<T> for Result<T, E> {
    fn input_context(self, what: impl std::fmt::Display) -> Result<T, CliError> {
        self.map_err(|e| CliError::Input(e.into().context(what.to_string())))
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Runtime(e)
    }
}

/// The `--link SPEC` arguments, parsed; the error names the flag (exit code 2).
pub(crate) fn parse_links(links: &[String]) -> Result<Vec<LinkSpec>, CliError> {
    links.iter().map(|s| s.parse::<LinkSpec>()).collect::<Result<_, _>>().input_context("--link")
}

/// Starts a router over `specs` (no status line, no tlog) and attaches one internal link named
/// `name`: the start-up shared by `propsonar mission` and `propsonar sitl`. A link that cannot
/// start is bad input (exit 2).
pub(crate) async fn router_with_internal_link(
    specs: Vec<LinkSpec>,
    name: &str,
) -> Result<(propsonar_router::Router, propsonar_router::InternalLink), CliError> {
    use propsonar_router::{Router, RouterOptions, ServiceOptions};
    let router = Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: std::time::Duration::ZERO,
        tlog: None,
    });
    for spec in specs {
        propsonar_router::link::start(
            propsonar_router::link::LinkConfig::new(spec),
            router.handle(),
        )
        .await
        .map_err(|e| CliError::Input(e.into()))?;
    }
    let internal = router.add_internal_link(name).await.map_err(|e| CliError::Runtime(e.into()))?;
    Ok((router, internal))
}

/// Whether log lines may carry ANSI colour: only on a terminal, and never when `NO_COLOR` is set to
/// a non-empty value (<https://no-color.org>).
pub fn use_colour(stderr_is_terminal: bool, no_color: Option<&OsStr>) -> bool {
    stderr_is_terminal && no_color.is_none_or(OsStr::is_empty)
}

/// clap value parser of `--threads`: an integer in 1..=[`MAX_THREADS`].
pub fn parse_threads(s: &str) -> Result<usize, String> {
    parse_in_range(s, 1, MAX_THREADS)
}

/// Parses an integer and checks it lies in `min..=max`; the error names the range (for clap
/// value parsers, which add the flag's name).
pub fn parse_in_range(s: &str, min: usize, max: usize) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("'{s}' is not a whole number"))?;
    if (min..=max).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is out of range ({min} to {max})"))
    }
}

/// Steps of the progress bars: the bar shows tenths of a percent.
pub const PROGRESS_STEPS: u64 = 1000;

/// A progress bar on standard error when it is a terminal, `None` otherwise (logs and pipes get
/// no progress output). Feed it fractions with [`show_progress`].
pub fn progress_bar() -> Option<indicatif::ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(PROGRESS_STEPS);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {percent:>3}% {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar
    })
}

/// Moves `bar` (if any) to `fraction` (0..=1) of the job, with `message` when it is not empty.
pub fn show_progress(bar: Option<&indicatif::ProgressBar>, fraction: f64, message: &str) {
    if let Some(bar) = bar {
        bar.set_position((fraction.clamp(0.0, 1.0) * PROGRESS_STEPS as f64) as u64);
        if !message.is_empty() {
            bar.set_message(message.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(use_colour(true, None));
        assert!(!use_colour(false, None), "a pipe or file gets no colour");
        assert!(!use_colour(true, Some(OsStr::new("1"))), "NO_COLOR=1 wins over a terminal");
        assert!(!use_colour(false, Some(OsStr::new("1"))));
        // no-color.org: an empty NO_COLOR does not disable colour.
        assert!(use_colour(true, Some(OsStr::new(""))));
    }

    #[test]
    fn threads_are_range_checked() {
        assert_eq!(parse_threads("1"), Ok(1));
        assert_eq!(parse_threads(&MAX_THREADS.to_string()), Ok(MAX_THREADS));
        for bad in ["0", "1000000", "-1", "", "two", "1.5", "99999999999999999999999"] {
            let e = parse_threads(bad).expect_err(bad);
            assert!(!e.contains('\n'), "one line: {e}");
        }
        assert_eq!(parse_threads("257"), Err("257 is out of range (1 to 256)".into()));
    }
}
