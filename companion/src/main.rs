//! The `propsonar` binary: parses the command line and dispatches to `propsonar::cli::*`.

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use propsonar::cli::CliError;

/// `--version`: the crate version and the git revision it was built from (build.rs).
const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("PROPSONAR_GIT_REV"), ")");

/// Acoustic wall-distance sensor from propeller noise: estimate, simulate, route MAVLink, hold a wall.
#[derive(Debug, Parser)]
#[command(name = "propsonar", version = VERSION, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Each subcommand adds one variant here and one arm in `run` (keep the edits to those two places).
#[derive(Debug, Subcommand)]
enum Command {
    /// Route MAVLink between serial, UDP and TCP links (router + companion heartbeat).
    Run(propsonar::cli::run::Args),
    /// Estimate the wall distance from a two-mic WAV (CSV/JSONL, optional delay-time heatmap).
    Estimate(propsonar::cli::estimate::Args),
    /// Estimate in real time from a sound card or a pipe; records, MAVLink DISTANCE_SENSOR, web view.
    Listen(propsonar::cli::listen::Args),
    /// Render a simulated two-mic recording near a wall (WAV + truth sidecar).
    Simulate(propsonar::cli::simulate::Args),
    /// Run the accuracy evaluation on simulated scenes (report, CSV and plots).
    Eval(propsonar::cli::eval::Args),
    /// Closed-loop wall hold in SITL: the paper's square and sine tests, report + plots, no hardware.
    Demo(propsonar::cli::demo::Args),
    /// Fly a scripted wall-hold mission (TOML) against a real or mock autopilot; CSV log + metrics.
    Mission(propsonar::cli::mission::Args),
    /// Mock autopilot (ArduPilot/PX4-like) with simulated vehicle and sensors, or the sensor alone.
    Sitl(propsonar::cli::sitl::Args),
    /// Print a shell completion script to stdout (for packagers).
    #[command(hide = true)]
    Completions(propsonar::cli::manual::CompletionsArgs),
    /// Write the man pages (propsonar.1 and one per subcommand) into a directory (for packagers).
    #[command(hide = true)]
    Man(propsonar::cli::manual::ManArgs),
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run(args) => propsonar::cli::run::run(args),
        Command::Estimate(args) => propsonar::cli::estimate::run(args),
        Command::Listen(args) => propsonar::cli::listen::run(args),
        Command::Simulate(args) => propsonar::cli::simulate::run(args),
        Command::Eval(args) => propsonar::cli::eval::run(args),
        Command::Demo(args) => propsonar::cli::demo::run(args),
        Command::Mission(args) => propsonar::cli::mission::run(args),
        Command::Sitl(args) => propsonar::cli::sitl::run(args),
        Command::Completions(args) => propsonar::cli::manual::completions(args, Cli::command()),
        Command::Man(args) => propsonar::cli::manual::man_pages(args, Cli::command()),
    }
}

fn main() -> ExitCode {
    let ansi = propsonar::cli::use_colour(
        std::io::stderr().is_terminal(),
        std::env::var_os("NO_COLOR").as_deref(),
    );
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_ansi(ansi)
        .with_writer(std::io::stderr)
        .init();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version to stdout with exit 0, usage errors with exit 2.
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
