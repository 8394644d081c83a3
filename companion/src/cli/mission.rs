//! `propsonar mission FILE --link ...`: fly a TOML wall-hold mission against a real or mock
//! autopilot through the router; writes the CSV log as it flies and the paper's metrics at the end.
//!
//! Every way out hands the vehicle back: the mission's end, the deadline, SIGINT or SIGTERM stop
//! the setpoints and ask for the autopilot's hold mode, confirmed by COMMAND_ACK and HEARTBEAT.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use super::{parse_links, CliError, InputContext};
use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::session::{
    ReleaseStatus, SessionConfig, ACOUSTIC_SENSOR_COMPONENT_ID, AUTOPILOT_COMPONENT_ID,
    RANGEFINDER_COMPONENT_ID,
};
use propsonar_control::mission::{write_row, LogRow, Mission, RunnerState, CSV_HEADER};
use propsonar_control::{ControlLaw, ControllerConfig, OutputKind};
use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;
use propsonar_router::node::{drive, DriveEnd, Instant, Node, Sender};
use propsonar_sitl::truth_report::{truth_from, TRUTH_FRESH_S};

/// Longest sleep of the driver between the core's timers: the stop flag is watched this often.
const MAX_IDLE: Duration = propsonar_autopilot::companion::CONTROL_PERIOD;
/// Time allowed beyond the mission for finding the autopilot and engaging (s).
const ENGAGE_MARGIN_S: f64 = 30.0;
/// Time allowed for the hand-back to be confirmed once asked for (s): the 1 s target plus one
/// 1 Hz HEARTBEAT period and link latency.
const RELEASE_GRACE: Duration = Duration::from_millis(2500);

/// A (system id, component id) pair written `SYS:COMP`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MavId(pub u8, pub u8);

impl std::str::FromStr for MavId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (sys, comp) = s.split_once(':').ok_or_else(|| format!("{s:?}: expected SYS:COMP"))?;
        let parse = |what: &str, v: &str| {
            v.trim()
                .parse::<u8>()
                .ok()
                .filter(|&x| x != 0)
                .ok_or_else(|| format!("{s:?}: {what} must be 1..=255"))
        };
        Ok(MavId(parse("system id", sys)?, parse("component id", comp)?))
    }
}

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
    /// Our system id (the vehicle's), 1..=255.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub sysid: u8,
    /// The autopilot, SYS:COMP (default: SYSID:1). Other autopilots are ignored.
    #[arg(long)]
    pub autopilot: Option<MavId>,
    /// The acoustic sensor, SYS:COMP (default: SYSID:158, as `propsonar sitl` and the firmware send).
    #[arg(long)]
    pub sensor: Option<MavId>,
    /// The optical rangefinder, SYS:COMP (default: SYSID:159). Other DISTANCE_SENSOR senders are ignored.
    #[arg(long)]
    pub rangefinder: Option<MavId>,
    /// Do not arm the vehicle (a real flight is armed by the pilot).
    #[arg(long)]
    pub no_arm: bool,
    /// CSV log (time, target, estimate, quality, truth/rangefinder, setpoint, mode), written as the
    /// mission flies.
    #[arg(long, default_value = "mission.csv")]
    pub log: PathBuf,
    /// Metrics JSON.
    #[arg(long)]
    pub metrics: Option<PathBuf>,
    /// Overwrite existing --log / --metrics files.
    #[arg(long)]
    pub force: bool,
    /// Control on the acoustic sensor's PROPSONAR_RANGE (float metres) while it comes, instead of
    /// DISTANCE_SENSOR's centimetres. The sensor must reach the companion on a link of its own:
    /// ArduPilot does not forward PROPSONAR_RANGE (docs/results/ardupilot-forwarding.md).
    /// Experimental, off by default: on ArduCopter SITL the plausibility test tripped on honest
    /// readings 1.7 s in (drift 6.0 mm against a 6.0 mm bound; `tests/real_sitl/fly.py ardupilot
    /// --full-range`), see SessionConfig::full_range.
    #[arg(long)]
    pub full_range: bool,
}

/// Checks an output path before anything flies: its folder exists and it is not overwritten
/// without `--force`.
fn check_output(flag: &str, path: &Path, force: bool) -> Result<(), CliError> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(CliError::input(format!(
            "{flag} {}: folder {} does not exist",
            path.display(),
            parent.display()
        )));
    }
    if path.is_dir() {
        return Err(CliError::input(format!("{flag} {} is a folder", path.display())));
    }
    if path.exists() && !force {
        return Err(CliError::input(format!(
            "{flag} {} exists (use --force to overwrite)",
            path.display()
        )));
    }
    Ok(())
}

/// The mission CSV, one flushed line per control tick.
#[derive(Debug)]
struct LogFile {
    out: BufWriter<File>,
    written: usize,
    error: Option<std::io::Error>,
}

impl LogFile {
    fn create(path: &Path) -> Result<Self, CliError> {
        let file = File::create(path).input_context(format!("--log {}", path.display()))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{CSV_HEADER}")
            .and_then(|()| out.flush())
            .input_context(format!("--log {}", path.display()))?;
        Ok(LogFile { out, written: 0, error: None })
    }

    /// Writes the rows not written yet; the first error is kept (the flight goes on).
    fn append(&mut self, rows: &[LogRow]) {
        if self.error.is_some() {
            return;
        }
        for row in rows.iter().skip(self.written) {
            if let Err(e) = write_row(&mut self.out, row).and_then(|()| self.out.flush()) {
                tracing::warn!("mission log: {e}; the flight goes on without it");
                self.error = Some(e);
                return;
            }
            self.written += 1;
        }
    }
}

/// The companion core as driven in real time: logs every tick, hands back on a stop request or
/// at the deadline, and is done once the hand-back settled.
#[derive(Debug)]
struct MissionNode<'a> {
    core: &'a mut CompanionCore,
    log: LogFile,
    stop: Arc<AtomicBool>,
    deadline_s: f64,
    stopped_at_s: Option<f64>,
    /// The simulated sensor's true distance ("SIM_TRUTH", real-autopilot SITL runs) and when.
    truth: Option<(f64, f64)>,
}

impl Node for MissionNode<'_> {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        // the truth only from the configured acoustic sensor, for the log and the metrics
        let sender = (u8::try_from(header.system_id).ok(), header.component_id);
        let sensor = self.core.session().config().acoustic_sensor_id;
        if sender == (Some(sensor.0), sensor.1) {
            if let Some(d) = truth_from(message) {
                self.truth = Some((now.as_secs_f64(), d));
                return;
            }
        }
        self.core.handle_message(now, header, message);
    }

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        Node::poll_transmit(&mut *self.core)
    }

    fn poll_timeout(&self) -> Option<Instant> {
        self.core.poll_timeout()
    }

    fn handle_timeout(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        let asked = self.stop.load(Ordering::SeqCst) || now_s >= self.deadline_s;
        if asked && self.stopped_at_s.is_none() {
            self.stopped_at_s = Some(now_s);
            tracing::warn!(t_s = now_s, "stopping: handing the vehicle back");
            self.core.release(now);
        }
        let truth = self.truth.filter(|&(t, _)| now_s - t <= TRUTH_FRESH_S).map(|(_, d)| d);
        if self.core.handle_tick(now, truth) {
            self.log.append(self.core.runner().log());
        }
    }

    fn done(&self) -> bool {
        self.core.release_settled()
    }
}

/// Sets `stop` on SIGINT or SIGTERM (a second signal is left to the default handlers' callers).
fn watch_signals(stop: Arc<AtomicBool>) -> Result<(), CliError> {
    #[cfg(unix)]
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .map_err(|e| CliError::Runtime(e.into()))?;
    tokio::spawn(async move {
        #[cfg(unix)]
        let terminate = term.recv();
        #[cfg(not(unix))]
        let terminate = std::future::pending::<Option<()>>();
        tokio::select! {
            _ = tokio::signal::ctrl_c() => tracing::warn!("SIGINT"),
            _ = terminate => tracing::warn!("SIGTERM"),
        }
        stop.store(true, Ordering::SeqCst);
    });
    Ok(())
}

fn session_config(args: &Args) -> SessionConfig {
    let id = |given: Option<MavId>, comp| given.map_or((args.sysid, comp), |MavId(s, c)| (s, c));
    SessionConfig {
        arm: !args.no_arm,
        autopilot_id: id(args.autopilot, AUTOPILOT_COMPONENT_ID),
        acoustic_sensor_id: id(args.sensor, ACOUSTIC_SENSOR_COMPONENT_ID),
        rangefinder_id: id(args.rangefinder, RANGEFINDER_COMPONENT_ID),
        full_range: args.full_range,
        ..SessionConfig::for_vehicle(args.sysid)
    }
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
    let mut core =
        CompanionCore::new(mission.clone(), controller, session_config(&args), args.feedback)
            .input_context("controller")?;
    // output paths are checked (and the log started) before anything is armed
    check_output("--log", &args.log, args.force)?;
    if let Some(path) = &args.metrics {
        check_output("--metrics", path, args.force)?;
    }
    let log = LogFile::create(&args.log)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.into()))?;
    let stop = Arc::new(AtomicBool::new(false));
    let (end, stopped_at_s, log_error) = runtime.block_on(async {
        watch_signals(stop.clone())?;
        let (router, mut internal) = super::router_with_internal_link(specs, "mission").await?;
        let deadline_s = mission.duration_s() + ENGAGE_MARGIN_S;
        let mut node = MissionNode {
            core: &mut core,
            log,
            stop: stop.clone(),
            deadline_s,
            stopped_at_s: None,
            truth: None,
        };
        let hard_deadline = Duration::from_secs_f64(deadline_s) + RELEASE_GRACE;
        let end = drive(&mut node, &mut internal, MAX_IDLE, Some(hard_deadline)).await;
        if end == DriveEnd::Interrupted {
            // SIGINT ended the drive before the hand-back: keep the link up while it is sent
            stop.store(true, Ordering::SeqCst);
            drive(&mut node, &mut internal, MAX_IDLE, Some(RELEASE_GRACE)).await;
        }
        router.shutdown().await;
        let MissionNode { log, stopped_at_s, .. } = node;
        Ok::<_, CliError>((end, stopped_at_s, log.error))
    })?;
    let released = core.session().release_status();
    match released {
        ReleaseStatus::Confirmed { after_s } => {
            tracing::info!(after_s, "hand-back confirmed by COMMAND_ACK and HEARTBEAT");
        }
        ReleaseStatus::NotRequested => {}
        other => tracing::warn!(?other, "hand-back not confirmed: check the vehicle's mode"),
    }
    let runner = core.runner();
    let metrics = runner.metrics();
    let json = serde_json::to_string_pretty(&metrics).map_err(|e| CliError::Runtime(e.into()))?;
    if let Some(path) = &args.metrics {
        std::fs::write(path, &json).input_context(format!("--metrics {}", path.display()))?;
    }
    println!("{json}");
    if let Some(e) = log_error {
        return Err(CliError::Runtime(anyhow::anyhow!("--log {}: {e}", args.log.display())));
    }
    match (runner.state(), stopped_at_s) {
        (RunnerState::Finished, None) => Ok(()),
        (state, Some(t)) => Err(CliError::Runtime(anyhow::anyhow!(
            "mission stopped at {t:.1} s ({state:?}, {end:?}); hand-back {released:?}"
        ))),
        (state, None) => {
            Err(CliError::Runtime(anyhow::anyhow!("mission did not finish: {state:?} ({end:?})")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mav_ids_parse_and_bad_ones_are_named() {
        assert_eq!("1:158".parse::<MavId>(), Ok(MavId(1, 158)));
        for bad in ["1", "0:1", "1:0", "256:1", "a:b", ":", "1:158:2"] {
            assert!(bad.parse::<MavId>().is_err(), "{bad}");
        }
    }

    #[test]
    fn output_paths_are_checked_before_flight() {
        let dir = tempfile::tempdir().expect("tempdir");
        let missing = dir.path().join("nope").join("m.csv");
        let e = check_output("--log", &missing, false).expect_err("missing folder");
        assert!(e.to_string().contains("does not exist"), "{e}");
        let existing = dir.path().join("m.csv");
        std::fs::write(&existing, "old").expect("write");
        let e = check_output("--log", &existing, false).expect_err("exists");
        assert!(e.to_string().contains("--force"), "{e}");
        assert!(check_output("--log", &existing, true).is_ok());
        assert!(check_output("--log", dir.path(), true).is_err(), "a folder");
        assert!(check_output("--log", &dir.path().join("new.csv"), false).is_ok());
    }

    #[test]
    fn full_range_is_off_unless_asked_for() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            args: Args,
        }
        let parse = |extra: &[&str]| {
            let base = ["mission", "m.toml", "--link", "udp-server:127.0.0.1:14550"];
            Cli::parse_from(base.iter().chain(extra)).args
        };
        assert!(!session_config(&parse(&[])).full_range);
        assert!(session_config(&parse(&["--full-range"])).full_range);
    }
}
