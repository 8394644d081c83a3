//! `propsonar mission FILE --link ...`: fly a TOML wall-hold mission against a real or mock
//! autopilot through the router; writes the CSV log and the paper's metrics.

use std::path::PathBuf;
use std::time::Duration;

use super::{parse_links, CliError, InputContext};
use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::session::SessionConfig;
use propsonar_control::mission::{write_csv, Mission, RunnerState};
use propsonar_control::{ControlLaw, ControllerConfig, OutputKind};
use propsonar_router::node::drive;

/// Control tick period (s): 20 Hz, above PX4's 10 Hz streaming need.
const TICK: Duration = Duration::from_millis(50);
/// Time allowed beyond the mission for finding the autopilot and engaging (s).
const ENGAGE_MARGIN_S: f64 = 30.0;

/// Run a wall-hold mission.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Mission TOML (see examples/missions/).
    pub file: PathBuf,
    /// Links to the autopilot and sensor (udp-server:, udp-client:, tcp-client:, serial:...). Repeatable.
    #[arg(long = "link", required = true)]
    pub links: Vec<String>,
    /// Control law: tracking (default) or paper (x_c = Kp (x_t - x_p)).
    #[arg(long, default_value = "tracking")]
    pub law: ControlLaw,
    /// Setpoint kind: position (default) or velocity (ArduPilot only).
    #[arg(long, default_value = "position")]
    pub output: OutputKind,
    /// Which DISTANCE_SENSOR feeds the controller: acoustic (default) or rangefinder (laser).
    #[arg(long, default_value = "acoustic")]
    pub feedback: Feedback,
    /// Closest wall distance ever commanded (m).
    #[arg(long, default_value_t = propsonar_control::config::MIN_WALL_DISTANCE_M)]
    pub min_distance: f64,
    /// Our system id (the vehicle's).
    #[arg(long, default_value_t = 1)]
    pub sysid: u8,
    /// Do not arm the vehicle (a real flight is armed by the pilot).
    #[arg(long)]
    pub no_arm: bool,
    /// CSV log (time, target, estimate, quality, truth/rangefinder, setpoint, mode).
    #[arg(long, default_value = "mission.csv")]
    pub log: PathBuf,
    /// Metrics JSON.
    #[arg(long)]
    pub metrics: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let mission = Mission::load(&args.file).input_context("mission")?;
    let specs = parse_links(&args.links)?;
    let controller = ControllerConfig {
        law: args.law,
        output: args.output,
        min_distance_m: args.min_distance,
        ..Default::default()
    };
    let session = SessionConfig { system_id: args.sysid, arm: !args.no_arm, ..Default::default() };
    let mut core = CompanionCore::new(mission.clone(), controller, session, args.feedback)
        .input_context("controller")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.into()))?;
    let end = runtime.block_on(async {
        let (router, mut internal) = super::router_with_internal_link(specs, "mission").await?;
        let deadline = Duration::from_secs_f64(mission.duration_s() + ENGAGE_MARGIN_S);
        let end = drive(&mut core, &mut internal, TICK, Some(deadline)).await;
        // let the hand-back command go out
        tokio::time::sleep(Duration::from_millis(200)).await;
        router.shutdown().await;
        Ok::<_, CliError>(end)
    })?;
    let runner = core.runner();
    let file =
        std::fs::File::create(&args.log).input_context(format!("--log {}", args.log.display()))?;
    write_csv(std::io::BufWriter::new(file), runner.log())
        .map_err(|e| CliError::Runtime(e.into()))?;
    let metrics = runner.metrics();
    let json = serde_json::to_string_pretty(&metrics).map_err(|e| CliError::Runtime(e.into()))?;
    if let Some(path) = &args.metrics {
        std::fs::write(path, &json).input_context(format!("--metrics {}", path.display()))?;
    }
    println!("{json}");
    match (runner.state(), end) {
        (RunnerState::Finished, _) => Ok(()),
        (state, end) => {
            Err(CliError::Runtime(anyhow::anyhow!("mission did not finish: {state:?} ({end:?})")))
        }
    }
}
