//! `propsonar sitl`: the mock autopilot (ArduPilot-like or PX4-like) with its simulated vehicle,
//! rangefinder and acoustic sensor, on links, in real time (QGroundControl or MAVProxy can watch);
//! or with `--sensor-only` the simulated sensor alone, following a real autopilot.

use std::net::SocketAddr;
use std::time::Duration;

use propsonar_dsp::Method;

use super::web::TappedSensor;
use super::{parse_links, CliError};
use propsonar_autopilot::modes::Flavour;
use propsonar_router::node::fault::{FaultyNode, LinkFault};
use propsonar_router::node::{drive, Node};
use propsonar_sitl::acoustic_sensor::{AcousticNoise, AcousticSensor};
use propsonar_sitl::mock_autopilot::MockAutopilot;
use propsonar_sitl::nodes::{SensorOnlyNode, SensorSlot, SitlNode};
use propsonar_sitl::sensor::{RangefinderSensor, WallSensor};
use propsonar_sitl::sensor_fault::{FaultySensor, SensorFaultPlan};
use propsonar_sitl::vehicle::{Vehicle, VehicleParams};
use propsonar_sitl::world::{ACOUSTIC_COMPONENT_ID, RANGEFINDER_COMPONENT_ID};
use propsonar_web::tap::MavlinkView;
use propsonar_web::{Hub, Update};

/// Longest sleep of the driver between the nodes' timers (their step is 5 ms anyway).
const MAX_IDLE: Duration = propsonar_sitl::nodes::SIM_STEP;
/// Longest `--duration` (s): 30 days.
const MAX_DURATION_S: f64 = 30.0 * 86_400.0;
/// Farthest wall from the local origin (m).
const MAX_WALL_NORTH_M: f64 = 10_000.0;
/// Farthest start from the wall (m): the sensors' useful range ends well before.
const MAX_START_DISTANCE_M: f64 = 5.0;

/// Which acoustic method the simulated sensor runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorMethod {
    Beam,
    Channel,
    /// No acoustic sensor (rangefinder only).
    None,
}

/// Mock autopilot + simulated vehicle and sensors.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Links to serve (e.g. udp-server:127.0.0.1:14560 for a companion, udp-client:127.0.0.1:14550 for QGroundControl). Repeatable.
    #[arg(long = "link", required = true)]
    pub links: Vec<String>,
    /// Autopilot behaviour: ardupilot or px4.
    #[arg(long, default_value = "ardupilot")]
    pub autopilot: Flavour,
    /// Acoustic sensor method.
    #[arg(long, value_enum, default_value = "beam")]
    pub method: SensorMethod,
    /// The wall is this far north of the local origin (m).
    #[arg(long, default_value_t = 3.0)]
    pub wall_north: f64,
    /// The vehicle starts this far from the wall (m).
    #[arg(long, default_value_t = 0.2)]
    pub start_distance: f64,
    /// Simulate only the sensor, following a real autopilot's LOCAL_POSITION_NED and ATTITUDE.
    #[arg(long)]
    pub sensor_only: bool,
    /// Also send the optical rangefinder's DISTANCE_SENSOR (type LASER).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub rangefinder: bool,
    /// System id of the mock autopilot (with --sensor-only: of the autopilot to follow), 1..=255.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub sysid: u8,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Lose all traffic (both ways) from START for LEN seconds after start. Repeatable.
    #[arg(long = "drop-window", value_name = "START:LEN", allow_hyphen_values = true)]
    pub drop_windows: Vec<String>,
    /// Lose each message (both ways) with probability P (0..=1).
    #[arg(long = "loss", value_name = "P", allow_hyphen_values = true)]
    pub loss: Option<f64>,
    /// The sensors send nothing from START for LEN seconds after start. Repeatable.
    #[arg(long = "sensor-stall", value_name = "START:LEN", allow_hyphen_values = true)]
    pub sensor_stalls: Vec<String>,
    /// Replace each sensor reading by a confident, wrong one with probability P (0..=1).
    #[arg(long = "outliers", value_name = "P", allow_hyphen_values = true)]
    pub outliers: Option<f64>,
    /// Seed of the injected faults (default: --seed).
    #[arg(long)]
    pub fault_seed: Option<u64>,
    /// Serve the live web view at this address (e.g. 127.0.0.1:8080): the acoustic sensor's
    /// distance and delay-time heatmap, the mock autopilot's state, the link counters.
    #[arg(long, value_name = "ADDR")]
    pub web: Option<SocketAddr>,
}

/// The faults asked for on the command line, validated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Faults {
    /// Link drop windows `(start_s, length_s)` and the loss probability.
    pub drops_s: Vec<(f64, f64)>,
    pub loss: f64,
    pub sensor: SensorFaultPlan,
    pub seed: u64,
}

impl Faults {
    /// Parses and checks the fault flags; the error names the flag (exit 2).
    pub fn from_args(args: &Args) -> Result<Self, CliError> {
        let windows = |flag: &str, values: &[String]| -> Result<Vec<(f64, f64)>, CliError> {
            values.iter().map(|v| parse_window(flag, v)).collect()
        };
        Ok(Faults {
            drops_s: windows("--drop-window", &args.drop_windows)?,
            loss: parse_probability("--loss", args.loss)?,
            sensor: SensorFaultPlan {
                stalls_s: windows("--sensor-stall", &args.sensor_stalls)?,
                outlier_probability: parse_probability("--outliers", args.outliers)?,
            },
            seed: args.fault_seed.unwrap_or(args.seed),
        })
    }

    fn link(&self) -> Option<LinkFault> {
        if self.drops_s.is_empty() && self.loss == 0.0 {
            return None;
        }
        Some(LinkFault::new(self.seed).with_drops_s(&self.drops_s).with_loss(self.loss))
    }

    fn wrap_sensor(&self, sensor: Box<dyn WallSensor>, k: u64) -> Box<dyn WallSensor> {
        if self.sensor == SensorFaultPlan::default() {
            return sensor;
        }
        Box::new(FaultySensor::new(sensor, self.sensor.clone(), self.seed ^ k))
    }
}

/// `START:LEN` in seconds: START >= 0, LEN > 0, both within `--duration`'s limit.
fn parse_window(flag: &str, value: &str) -> Result<(f64, f64), CliError> {
    let bad = || {
        CliError::input(format!(
            "{flag} {value:?}: expected START:LEN in seconds, START >= 0 and 0 < LEN, both <= {MAX_DURATION_S}"
        ))
    };
    let (a, d) = value.split_once(':').ok_or_else(bad)?;
    let (a, d): (f64, f64) =
        (a.trim().parse().map_err(|_| bad())?, d.trim().parse().map_err(|_| bad())?);
    let ok = (0.0..=MAX_DURATION_S).contains(&a) && d > 0.0 && d <= MAX_DURATION_S;
    ok.then_some((a, d)).ok_or_else(bad)
}

/// A probability flag: 0 when absent, else in 0..=1.
fn parse_probability(flag: &str, value: Option<f64>) -> Result<f64, CliError> {
    match value {
        None => Ok(0.0),
        Some(p) if (0.0..=1.0).contains(&p) => Ok(p),
        Some(p) => Err(CliError::input(format!("{flag} {p}: must be a probability in [0, 1]"))),
    }
}

fn sensors(args: &Args, faults: &Faults, hub: Option<&Hub>) -> Result<Vec<SensorSlot>, CliError> {
    let mut out = Vec::new();
    if args.rangefinder {
        out.push(SensorSlot::new(
            faults.wrap_sensor(
                Box::new(RangefinderSensor::new(args.seed ^ 0x0a5e_7000)),
                u64::from(RANGEFINDER_COMPONENT_ID),
            ),
            RANGEFINDER_COMPONENT_ID,
        ));
    }
    let method = match args.method {
        SensorMethod::Beam => Some(Method::Beam),
        SensorMethod::Channel => Some(Method::Channel),
        SensorMethod::None => None,
    };
    if let Some(m) = method {
        let sensor: Box<dyn WallSensor> = Box::new(
            AcousticSensor::new(m, &AcousticNoise::default(), args.seed)
                .map_err(|e| CliError::Runtime(e.into()))?,
        );
        let mut sensor = faults.wrap_sensor(sensor, u64::from(ACOUSTIC_COMPONENT_ID));
        if let Some(hub) = hub {
            sensor = Box::new(TappedSensor::new(sensor, hub.clone()));
        }
        out.push(SensorSlot::new(sensor, ACOUSTIC_COMPONENT_ID));
    }
    Ok(out)
}

/// The node `propsonar sitl` runs, with its faults (what [`run`] drives in real time; a test can
/// drive it on virtual time).
pub fn node(args: &Args) -> Result<Box<dyn Node>, CliError> {
    let faults = check(args)?;
    build(args, &faults, None)
}

/// Checks the flags (exit 2 with a one-line error) and returns the faults asked for.
fn check(args: &Args) -> Result<Faults, CliError> {
    if !(args.wall_north.is_finite() && args.wall_north.abs() <= MAX_WALL_NORTH_M) {
        return Err(CliError::input(format!(
            "--wall-north {} must be within +-{MAX_WALL_NORTH_M} m",
            args.wall_north
        )));
    }
    if !(args.start_distance > 0.0 && args.start_distance <= MAX_START_DISTANCE_M) {
        return Err(CliError::input(format!(
            "--start-distance {} must be in (0, {MAX_START_DISTANCE_M}] m",
            args.start_distance
        )));
    }
    if args.duration.is_some_and(|d| !(d > 0.0 && d <= MAX_DURATION_S)) {
        return Err(CliError::input(format!(
            "--duration must be in (0, {MAX_DURATION_S}] s (30 days)"
        )));
    }
    Faults::from_args(args)
}

/// `node` behind the link faults, if any.
fn with_link_fault<N: Node + 'static>(node: N, fault: Option<LinkFault>) -> Box<dyn Node> {
    match fault {
        Some(fault) => Box::new(FaultyNode::new(node, fault)),
        None => Box::new(node),
    }
}

fn build(args: &Args, faults: &Faults, hub: Option<&Hub>) -> Result<Box<dyn Node>, CliError> {
    let slots = sensors(args, faults, hub)?;
    Ok(if args.sensor_only {
        let node = SensorOnlyNode::new(slots, args.wall_north).following(args.sysid);
        with_link_fault(node, faults.link())
    } else {
        let north = args.wall_north - args.start_distance;
        let vehicle = Vehicle::new(
            VehicleParams::default(),
            [north, 0.0, -1.5],
            0.0,
            args.seed ^ 0x5eed_0001,
        );
        let node = SitlNode::new(
            MockAutopilot::new(args.autopilot, args.sysid, vehicle),
            slots,
            args.wall_north,
            args.sysid,
        )
        .into_node();
        with_link_fault(node, faults.link())
    })
}

pub fn run(args: Args) -> Result<(), CliError> {
    let faults = check(&args)?;
    let specs = parse_links(&args.links)?;
    let hub = args.web.map(|_| Hub::new());
    let mut component = build(&args, &faults, hub.as_ref())?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.into()))?;
    runtime.block_on(async {
        let (router, mut internal) = super::router_with_internal_link(specs, "sitl").await?;
        let web = match (args.web, hub) {
            (Some(addr), Some(hub)) => {
                let source = Update::Source {
                    name: format!("sitl ({}, wall {} m north)", args.autopilot, args.wall_north),
                };
                let tap = Some(MavlinkView::controller_only());
                Some(super::web::start(addr, &router.handle(), hub, source, tap).await?)
            }
            _ => None,
        };
        if args.sensor_only {
            // the flavour is the followed autopilot's, logged when its HEARTBEAT arrives
            tracing::info!(follow_system_id = args.sysid, "sitl running: sensor only");
        } else {
            tracing::info!(autopilot = %args.autopilot, "sitl running: mock autopilot and sensors");
        }
        let end = drive(
            component.as_mut(),
            &mut internal,
            MAX_IDLE,
            args.duration.map(Duration::from_secs_f64),
        )
        .await;
        tracing::info!(?end, "sitl stopped");
        if let Some(web) = web {
            web.stop();
        }
        router.shutdown().await;
        Ok(())
    })
}
