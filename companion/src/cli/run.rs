//! `propsonar run`: the MAVLink router on real links (`--config FILE.toml` and/or `--link SPEC`),
//! with the companion's heartbeat and an optional .tlog, until Ctrl-C / SIGTERM or `--duration-s`.

use std::path::PathBuf;
use std::time::Duration;

use tokio::task::JoinHandle;

use super::{CliError, InputContext};
use propsonar_router::config::{dedup_window, limits, seconds_within, status_interval, RunConfig};
use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::tlog::TlogWriter;
use propsonar_router::{Router, ServiceOptions};

/// Tokio worker threads: links only move bytes, the router is one task; two match the target boards.
const WORKER_THREADS: usize = 2;

/// Route MAVLink between serial, UDP and TCP links.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run config (TOML): [router], [heartbeat] and [[link]] sections.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// A link, added to the config's: serial:DEV:BAUD, udp-server:IP:PORT, udp-client:IP:PORT,
    /// tcp-server:IP:PORT, tcp-client:HOST:PORT. Repeatable.
    #[arg(long = "link", value_name = "SPEC")]
    pub links: Vec<String>,
    /// Write every received frame to this .tlog file.
    #[arg(long, value_name = "FILE")]
    pub tlog: Option<PathBuf>,
    /// Do not send the companion's own HEARTBEAT.
    #[arg(long)]
    pub no_heartbeat: bool,
    /// System id of the companion's heartbeat (default 1, the vehicle's).
    #[arg(long)]
    pub sysid: Option<u8>,
    /// Component id of the companion's heartbeat (default 191, MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long)]
    pub compid: Option<u8>,
    /// Drop frames whose exact bytes were routed less than this many milliseconds ago.
    #[arg(long, value_name = "MS")]
    pub dedup_ms: Option<u64>,
    /// Seconds between status lines (0 = none).
    #[arg(long, value_name = "S")]
    pub status_interval_s: Option<f64>,
    /// Stop after this many seconds (default: run until Ctrl-C or SIGTERM).
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Serve the live web view at this address (e.g. 127.0.0.1:8080): the sensor's DISTANCE_SENSOR
    /// and delay series, the autopilot's state and every link's counters, from the routed MAVLink.
    #[arg(long, value_name = "ADDR")]
    pub web: Option<std::net::SocketAddr>,
}

/// Config file + command line, checked: everything `serve` needs.
#[derive(Debug)]
pub struct Plan {
    pub config: RunConfig,
    pub links: Vec<LinkConfig>,
    pub duration: Option<Duration>,
}

/// Merges the config file and the flags (flags win; `--link`s are added to the file's links).
pub fn plan(args: Args) -> Result<Plan, CliError> {
    let mut config = match &args.config {
        Some(path) => RunConfig::load(path).map_err(CliError::input)?,
        None => RunConfig::default(),
    };
    if let Some(tlog) = args.tlog {
        config.router.tlog = Some(tlog);
    }
    if args.no_heartbeat {
        config.heartbeat.enabled = false;
    }
    if let Some(sysid) = args.sysid {
        config.heartbeat.system_id = sysid;
    }
    if let Some(compid) = args.compid {
        config.heartbeat.component_id = compid;
    }
    if let Some(ms) = args.dedup_ms {
        dedup_window(ms, "--dedup-ms").map_err(CliError::input)?;
        config.router.dedup_window_ms = ms;
    }
    if let Some(s) = args.status_interval_s {
        status_interval(s, "--status-interval-s").map_err(CliError::input)?;
        config.router.status_interval_s = s;
    }
    config.validate().map_err(CliError::input)?;
    let duration = args
        .duration_s
        .map(|s| seconds_within(s, "--duration-s", limits::DURATION_S))
        .transpose()
        .map_err(CliError::input)?;
    let mut links = config.link_configs().map_err(CliError::input)?;
    for spec in &args.links {
        let spec: LinkSpec = spec.parse().map_err(CliError::input)?;
        links.push(LinkConfig::new(spec));
    }
    if links.is_empty() {
        return Err(CliError::input(
            "no links: give --link SPEC or a config with [[link]] sections",
        ));
    }
    Ok(Plan { config, links, duration })
}

/// The router and its link and heartbeat tasks, running.
#[derive(Debug)]
pub struct Running {
    pub router: Router,
    tasks: Vec<JoinHandle<()>>,
}

impl Running {
    /// Stops the router (final status line, tlog flushed) and every link task.
    pub async fn shutdown(self) {
        self.router.shutdown().await;
        for task in self.tasks {
            task.abort();
        }
    }
}

/// Starts the router, the links and the heartbeat on the current runtime. Components (the
/// wall-hold controller) attach afterwards with `running.router.add_internal_link(name)`.
pub async fn start(plan: &Plan) -> Result<Running, CliError> {
    let tlog = match &plan.config.router.tlog {
        Some(path) => {
            let file = std::fs::File::create(path)
                .input_context(format!("cannot create tlog {}", path.display()))?;
            Some(TlogWriter::new(std::io::BufWriter::new(file)))
        }
        None => None,
    };
    let options = ServiceOptions {
        routing: plan.config.router_options(),
        status_interval: status_interval(
            plan.config.router.status_interval_s,
            "router.status_interval_s",
        )
        .map_err(CliError::input)?,
        tlog,
    };
    let router = Router::spawn(options);
    let mut tasks: Vec<JoinHandle<()>> = Vec::new();
    for link_config in &plan.links {
        tracing::info!(link = %link_config.name, spec = %link_config.spec, "starting link");
        // A link that cannot bind or listen is bad input (a port in use, an address not ours).
        let task = match link::start(link_config.clone(), router.handle()).await {
            Ok(task) => task,
            Err(e) => {
                router.shutdown().await;
                for task in tasks {
                    task.abort();
                }
                return Err(CliError::input(e));
            }
        };
        tasks.push(task);
    }
    let heartbeat = &plan.config.heartbeat;
    if let (true, Some(period)) = (heartbeat.enabled, heartbeat.period()) {
        let internal =
            router.add_internal_link("heartbeat").await.map_err(|e| CliError::Runtime(e.into()))?;
        tasks.push(tokio::spawn(propsonar_router::heartbeat::run(
            internal,
            heartbeat.clone(),
            period,
        )));
    }
    Ok(Running { router, tasks })
}

/// Waits for Ctrl-C, SIGTERM or the end of `duration`.
pub async fn wait_for_stop(duration: Option<Duration>) -> Result<(), CliError> {
    let timer = async {
        match duration {
            Some(d) => tokio::time::sleep(d).await,
            None => std::future::pending().await,
        }
    };
    let mut terminate = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .map_err(|e| CliError::Runtime(e.into()))?;
    tokio::select! {
        _ = timer => {}
        _ = tokio::signal::ctrl_c() => tracing::info!("interrupted"),
        _ = terminate.recv() => tracing::info!("terminated"),
    }
    Ok(())
}

pub fn run(args: Args) -> Result<(), CliError> {
    let web = args.web;
    let plan = plan(args)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(WORKER_THREADS)
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.into()))?;
    runtime.block_on(async {
        let running = start(&plan).await?;
        let web_view = match web {
            Some(addr) => {
                let source = propsonar_web::Update::Source { name: "propsonar run".into() };
                let view = Some(propsonar_web::tap::MavlinkView::all());
                let handle = running.router.handle();
                match super::web::start(addr, &handle, propsonar_web::Hub::new(), source, view)
                    .await
                {
                    Ok(w) => Some(w),
                    Err(e) => {
                        running.shutdown().await;
                        return Err(e);
                    }
                }
            }
            None => None,
        };
        let stopped = wait_for_stop(plan.duration).await;
        if let Some(w) = web_view {
            w.stop();
        }
        running.shutdown().await;
        stopped
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args() -> Args {
        Args {
            config: None,
            links: vec!["udp-server:127.0.0.1:14550".into()],
            tlog: None,
            no_heartbeat: false,
            sysid: None,
            compid: None,
            dedup_ms: None,
            status_interval_s: None,
            duration_s: None,
            web: None,
        }
    }

    /// Issue 12's panicking values and the other extremes, for every numeric flag.
    const EXTREMES: [f64; 8] =
        [-1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e20, 1e-20, 1e9, -0.5];

    fn assert_input_error(result: Result<Plan, CliError>, flag: &str) {
        match result {
            Err(CliError::Input(e)) => {
                let message = e.to_string();
                assert!(message.contains(flag), "{message:?} should name {flag}");
                assert!(!message.contains('\n'), "{message:?} is not one line");
            }
            Err(other) => panic!("{flag}: not an input error: {other:?}"),
            Ok(plan) => panic!("{flag}: accepted {plan:?}"),
        }
    }

    #[test]
    fn extreme_flag_values_are_input_errors_not_panics() {
        for value in EXTREMES {
            assert_input_error(plan(Args { duration_s: Some(value), ..args() }), "--duration-s");
            assert_input_error(
                plan(Args { status_interval_s: Some(value), ..args() }),
                "--status-interval-s",
            );
        }
        assert_input_error(plan(Args { duration_s: Some(0.0), ..args() }), "--duration-s");
        assert_input_error(plan(Args { dedup_ms: Some(u64::MAX), ..args() }), "--dedup-ms");
    }

    proptest::proptest! {
        #[test]
        fn any_duration_or_interval_plans_or_fails_cleanly(duration in proptest::num::f64::ANY, interval in proptest::num::f64::ANY) {
            let result = plan(Args { duration_s: Some(duration), status_interval_s: Some(interval), ..args() });
            if let Err(e) = result {
                proptest::prop_assert!(matches!(e, CliError::Input(_)));
                proptest::prop_assert!(!e.to_string().contains('\n'));
            }
        }
    }
}
