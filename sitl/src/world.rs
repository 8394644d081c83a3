//! The in-process SITL world on a virtual clock: mock autopilot + vehicle, wall sensors and the
//! companion core, wired through real MAVLink frames, with fault injection (sensor stalls,
//! outlier readings, link drops, a pilot taking over; and for the fault campaign forged sensors,
//! an impostor autopilot, wind gusts, a mission abort and on-request streams). Runs much faster
//! than real time.

use propsonar_dialect::MavHeader;
use propsonar_router::node::fault::LinkFault;
use propsonar_router::node::{
    Duration, Instant, Node, OnPeriod, Outbox, Periodic, PeriodicNode, Sender, VirtualDriver,
};

use super::mock_autopilot::{MockAutopilot, SetpointCounters, StreamPolicy};
use super::nodes::{on_step_grid, Disturbances, SensorBank, SensorSlot, SitlNode, SIM_STEP};
use super::sensor::{RangefinderSensor, WallSensor};
use super::sensor_fault::{FaultySensor, SensorFaultPlan};
use super::vehicle::{Vehicle, VehicleParams};
use super::wall_truth::WallTruth;
use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::modes::Flavour;
use propsonar_autopilot::session::{ForeignCounters, ReleaseStatus, SessionConfig};
use propsonar_control::mission::{LogRow, Mission, MissionMetrics, RunnerState};
use propsonar_control::Implausible;
use propsonar_control::{ConfigError, ControlEvent, ControllerConfig, TimedEvent};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavDistanceSensor, MavMessage, MavModeFlag, MavSensorOrientation, MavState,
    MavType, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA,
};

/// The impostor's HEARTBEAT period.
const IMPOSTOR_PERIOD: Duration = Duration::from_secs(1);

/// Component ids of the simulated sensors (MAV_COMP_ID_PERIPHERAL and the next one).
pub const ACOUSTIC_COMPONENT_ID: u8 = 158;
pub const RANGEFINDER_COMPONENT_ID: u8 = 159;
/// The vehicle's system id.
pub const SYSTEM_ID: u8 = 1;
/// Extra time allowed for engaging before and handing back after the mission (s).
const MARGIN_S: f64 = 15.0;

/// Faults to inject, in mission-independent world time (s).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultPlan {
    /// The feedback sensor sends nothing in these windows `(start_s, duration_s)`.
    pub sensor_stalls: Vec<(f64, f64)>,
    /// Companion <-> autopilot traffic is lost both ways in these windows.
    pub link_drops: Vec<(f64, f64)>,
    /// Probability that a feedback reading is replaced by a confident, wrong one.
    pub outlier_probability: f64,
    /// The pilot switches to position hold at this time.
    pub pilot_takeover_s: Option<f64>,
}

/// A peer sending DISTANCE_SENSOR that starts at the true distance and creeps away from it (the
/// worst case: it follows the vehicle's true motion, so only the creep is wrong).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forger {
    /// The (system id, component id) it sends as: its own, or a configured sensor's (spoofed).
    pub sender: (u8, u8),
    pub start_s: f64,
    pub rate_hz: f64,
    /// How fast the forged distance walks away from the truth (m/s; + = farther).
    pub creep_m_s: f64,
    /// Sent as a laser (rangefinder) reading, else as ultrasound.
    pub optical: bool,
}

/// Faults beyond the demo's [`FaultPlan`] (the demo never sets these; the fault campaign does).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExtraFaults {
    pub forgers: Vec<Forger>,
    /// The mock autopilot streams position and attitude only when asked (a real autopilot's extra
    /// port); by default the world's port has its stream rates configured.
    pub streams_on_request: bool,
    /// Gusts towards the wall: (start_s, duration_s, acceleration m/s^2 along north).
    pub gusts: Vec<(f64, f64, f64)>,
    /// The autopilot's position estimate moves: (start_s, duration_s, north m), see
    /// [`Disturbances::estimate_shifts`].
    pub estimate_shifts: Vec<(f64, f64, f64)>,
    /// The companion is told to stop (SIGINT / SIGTERM) at this time.
    pub abort_s: Option<f64>,
    /// Another vehicle's autopilot (sysid 2) heartbeats from the start, before ours.
    pub impostor_autopilot: bool,
}

/// Everything a run needs.
#[derive(Debug, Clone)]
pub struct WorldConfig {
    pub flavour: Flavour,
    pub feedback: Feedback,
    pub mission: Mission,
    pub controller: ControllerConfig,
    pub vehicle: VehicleParams,
    /// Where the wall is: this far north of the local origin (m); the vehicle faces north.
    pub wall_north_m: f64,
    pub faults: FaultPlan,
    pub seed: u64,
    /// Keep this many lag bins of every acoustic delay series for the heatmap (0: none).
    pub keep_delay_bins: usize,
}

/// What a run produced.
#[derive(Debug)]
pub struct WorldResult {
    pub log: Vec<LogRow>,
    pub metrics: MissionMetrics,
    pub runner_state: RunnerState,
    pub events: Vec<TimedEvent>,
    pub counters: SetpointCounters,
    /// Smallest true distance over the whole run, engaging included (m).
    pub min_true_distance_m: f64,
    /// Mode changes of the autopilot (time, custom_mode).
    pub mode_changes: Vec<(f64, u32)>,
    /// Frames that failed the wire round trip (should be 0).
    pub wire_errors: u64,
    /// Delay series snapshots from the acoustic sensor: (mission time, true distance, series).
    pub delay_series: Vec<(f64, f64, Vec<f32>)>,
    /// Virtual time simulated (s).
    pub simulated_s: f64,
    pub setpoints_sent: u64,
    /// Smallest true wall distance of any position target the autopilot flew (m).
    pub min_commanded_true_distance_m: f64,
    /// Largest drift/bound ratio of the controller's plausibility test (1 = trip), and when (s).
    pub plausibility_peak: (f64, f64),
    pub implausible: Option<Implausible>,
    /// Frames the companion refused (unknown range senders, other autopilots).
    pub foreign: ForeignCounters,
    pub release: ReleaseStatus,
    /// Time from the hand-back request to the autopilot's mode change, when there was one (s).
    pub release_latency_s: Option<f64>,
}

impl WorldResult {
    pub fn count_events(&self, f: impl Fn(&ControlEvent) -> bool) -> usize {
        self.events.iter().filter(|e| f(&e.event)).count()
    }
}

/// A forged DISTANCE_SENSOR reading of `distance_m`.
fn forged_message(f: &Forger, time_boot_ms: u32, distance_m: f64) -> MavMessage {
    let cm = (distance_m * 100.0).round().clamp(0.0, f64::from(u16::MAX)) as u16;
    MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
        time_boot_ms,
        min_distance: 1,
        max_distance: 500,
        current_distance: cm,
        mavtype: if f.optical {
            MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER
        } else {
            MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND
        },
        id: 0,
        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
        covariance: 0,
        signal_quality: 100,
        ..Default::default()
    })
}

/// HEARTBEAT of another vehicle's ArduPilot.
fn impostor_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 4,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The impostor's system id.
pub const IMPOSTOR_SYSTEM_ID: u8 = 2;

/// Sends the forged readings of a [`Forger`], following the world's truth.
#[derive(Debug)]
struct ForgerNode {
    forger: Forger,
    truth: WallTruth,
    next_s: f64,
    outbox: Outbox,
}

impl Node for ForgerNode {
    fn handle_message(&mut self, _now: Instant, _header: &MavHeader, _message: &MavMessage) {}

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        self.outbox.pop()
    }

    fn poll_timeout(&self) -> Option<Instant> {
        // on the simulation grid: the forger's pace, sampled by the world step as the sensors are
        Some(on_step_grid(self.next_s))
    }

    fn handle_timeout(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        let f = self.forger;
        let Some(d) = self.truth.distance_m() else { return };
        while now_s + 1e-9 >= self.next_s {
            self.next_s += 1.0 / f.rate_hz;
            let msg = forged_message(&f, now.time_boot_ms(), d + f.creep_m_s * (now_s - f.start_s));
            self.outbox.push(f.sender, msg);
        }
    }
}

/// Another vehicle's autopilot: HEARTBEATs from the epoch (before ours) at 1 Hz.
#[derive(Debug)]
struct Impostor;

impl OnPeriod for Impostor {
    fn on_period(&mut self, _now: Instant, outbox: &mut Outbox) {
        outbox.push((IMPOSTOR_SYSTEM_ID, 1), impostor_heartbeat());
    }
}

/// The companion core as the world runs it: ticked with the true distance (for its log), told to
/// stop at the campaign's abort time, and watched for when it asks for the hand-back.
#[derive(Debug)]
struct WorldCompanion {
    core: CompanionCore,
    truth: WallTruth,
    abort_at: Option<Instant>,
    release_requested_s: Option<f64>,
    ticked_at: Option<Instant>,
}

impl Node for WorldCompanion {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        self.core.handle_message(now, header, message);
    }

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        Node::poll_transmit(&mut self.core)
    }

    fn poll_timeout(&self) -> Option<Instant> {
        let tick = self.core.next_tick();
        Some(self.abort_at.map_or(tick, |a| a.min(tick)))
    }

    fn handle_timeout(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        if self.abort_at.is_some_and(|a| now >= a) {
            self.abort_at = None;
            if !self.core.done() {
                self.release_requested_s = Some(now_s);
            }
            self.core.release(now);
        }
        let was_done = self.core.done();
        if self.core.handle_tick(now, self.truth.distance_m()) {
            self.ticked_at = Some(now);
            if !was_done && self.core.done() && self.truth.in_companion_mode() {
                self.release_requested_s.get_or_insert(now_s);
            }
        }
    }
}

/// Runs one mission to the end in the virtual-clock world. `acoustic` is the acoustic sensor
/// (required for `Feedback::Acoustic`); the rangefinder always runs, as the paper's reference.
pub fn run_world(
    config: &WorldConfig,
    acoustic: Option<Box<dyn WallSensor>>,
    progress: impl FnMut(f64),
) -> Result<WorldResult, ConfigError> {
    run_world_with(config, &ExtraFaults::default(), acoustic, progress)
}

/// [`run_world`] with the fault campaign's extra faults: builds the nodes, wraps the faulty ones
/// and runs them on the virtual driver.
pub fn run_world_with(
    config: &WorldConfig,
    extra: &ExtraFaults,
    acoustic: Option<Box<dyn WallSensor>>,
    mut progress: impl FnMut(f64),
) -> Result<WorldResult, ConfigError> {
    let start_north = config.wall_north_m - config.mission.initial_distance_m();
    let vehicle =
        Vehicle::new(config.vehicle, [start_north, 0.0, -1.5], 0.0, config.seed ^ 0x5eed_0001);
    let policy =
        if extra.streams_on_request { StreamPolicy::OnRequest } else { StreamPolicy::Unsolicited };
    let autopilot = MockAutopilot::new(config.flavour, SYSTEM_ID, vehicle).with_streams(policy);
    let disturbances = Disturbances {
        gusts: extra.gusts.clone(),
        estimate_shifts: extra.estimate_shifts.clone(),
        pilot_takeover_s: config.faults.pilot_takeover_s,
    };
    let mut sitl = SitlNode::new(autopilot, Vec::new(), config.wall_north_m, SYSTEM_ID)
        .with_disturbances(disturbances)
        .into_node();
    let truth = sitl.truth();
    let session = SessionConfig { system_id: SYSTEM_ID, ..SessionConfig::default() };
    let mut core = CompanionCore::new(
        config.mission.clone(),
        config.controller.clone(),
        session,
        config.feedback,
    )?;
    core.first_tick_at(Instant::ZERO + SIM_STEP);
    let mut companion = WorldCompanion {
        core,
        truth: truth.clone(),
        abort_at: extra.abort_s.map(Instant::from_secs_f64),
        release_requested_s: None,
        ticked_at: None,
    };
    // the feedback sensor carries the plan's sensor faults
    let plan = SensorFaultPlan {
        stalls_s: config.faults.sensor_stalls.clone(),
        outlier_probability: config.faults.outlier_probability,
    };
    let fault_seed = config.seed ^ 0x0071_1e75;
    let wrap = |sensor: Box<dyn WallSensor>, feedback: bool| -> Box<dyn WallSensor> {
        if feedback {
            Box::new(FaultySensor::new(sensor, plan.clone(), fault_seed))
        } else {
            sensor
        }
    };
    let rangefinder = Box::new(RangefinderSensor::new(config.seed ^ 0x0a5e_7000));
    let mut slots = vec![SensorSlot::new(
        wrap(rangefinder, config.feedback == Feedback::Rangefinder),
        RANGEFINDER_COMPONENT_ID,
    )];
    if let Some(sensor) = acoustic {
        slots.push(
            SensorSlot::new(
                wrap(sensor, config.feedback == Feedback::Acoustic),
                ACOUSTIC_COMPONENT_ID,
            )
            .keeping_delay_bins(config.keep_delay_bins),
        );
    }
    let mut sensors = SensorBank::new(slots, truth.clone(), SYSTEM_ID);
    let mut impostor = extra
        .impostor_autopilot
        .then(|| PeriodicNode::new(Impostor, Periodic::new(Instant::ZERO, IMPOSTOR_PERIOD)));
    let mut forgers: Vec<ForgerNode> = extra
        .forgers
        .iter()
        .map(|&forger| ForgerNode {
            forger,
            truth: truth.clone(),
            next_s: forger.start_s,
            outbox: Outbox::default(),
        })
        .collect();

    // nodes in the order today's loop served them: (impostor), autopilot, sensors, forgers, companion
    let first = usize::from(impostor.is_some());
    let (ap, sens, comp) = (first, first + 1, first + 2 + forgers.len());
    let mut driver = VirtualDriver::new();
    let link_fault = || LinkFault::new(config.seed).with_drops_s(&config.faults.link_drops);
    driver.connect_faulty(ap, comp, link_fault());
    driver.connect_faulty(comp, ap, link_fault());
    driver.connect(sens, comp);
    if impostor.is_some() {
        driver.connect(0, comp);
    }
    for k in 0..forgers.len() {
        driver.connect(first + 2 + k, comp);
    }

    let max_s = config.mission.duration_s() + 2.0 * MARGIN_S;
    let settle_release = extra != &ExtraFaults::default();
    let mut events = Vec::new();
    let mut release_latency_s = None;
    let mut now = Instant::ZERO;
    loop {
        let mut nodes: Vec<&mut dyn Node> = Vec::with_capacity(comp + 1);
        if let Some(i) = impostor.as_mut() {
            nodes.push(i);
        }
        nodes.push(&mut sitl);
        nodes.push(&mut sensors);
        nodes.extend(forgers.iter_mut().map(|f| f as &mut dyn Node));
        nodes.push(&mut companion);
        let Some(t) = driver.step(&mut nodes) else { break };
        now = t;
        let now_s = now.as_secs_f64();
        while let Some(ev) = companion.core.runner_mut().controller_mut().poll_event() {
            events.push(ev);
        }
        if release_latency_s.is_none() {
            if let Some(t0) = companion.release_requested_s {
                if !sitl.autopilot.in_companion_mode() {
                    release_latency_s = Some(now_s - t0);
                }
            }
        }
        if companion.ticked_at == Some(now) {
            progress(now_s / max_s);
            // campaign runs also wait for the hand-back's HEARTBEAT confirmation
            let settled = !settle_release || companion.core.release_settled();
            if companion.core.done() && !sitl.autopilot.in_companion_mode() && settled {
                break;
            }
        }
        if now_s >= max_s {
            break;
        }
    }
    let runner = companion.core.runner();
    let delay_series = sensors
        .slots
        .iter_mut()
        .flat_map(SensorSlot::take_delay_series)
        .filter_map(|(t_s, d, series)| {
            let mt = runner.mission_time_s(Instant::from_secs_f64(t_s));
            (mt >= 0.0 && mt.is_finite()).then_some((mt, d, series))
        })
        .collect();
    Ok(WorldResult {
        log: runner.log().to_vec(),
        metrics: runner.metrics(),
        runner_state: runner.state(),
        events,
        counters: sitl.autopilot.counters(),
        min_true_distance_m: sitl.min_true_distance_m(),
        mode_changes: sitl.autopilot.mode_changes().to_vec(),
        wire_errors: driver.wire_errors(),
        delay_series,
        simulated_s: now.as_secs_f64(),
        setpoints_sent: companion.core.session().sent_setpoints(),
        min_commanded_true_distance_m: sitl.min_commanded_true_distance_m(),
        plausibility_peak: {
            let (ratio, at) = runner.controller().plausibility_peak();
            (ratio, at.map_or(f64::NAN, Instant::as_secs_f64))
        },
        implausible: runner.controller().implausible(),
        foreign: companion.core.session().foreign(),
        release: companion.core.session().release_status(),
        release_latency_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_control::{ControlLaw, DisengageReason};

    fn short_square() -> Mission {
        let text = "name = \"short\"\ninitial_distance_m = 0.2\n[[segment]]\nkind = \"square\"\nlow_m = 0.12\nhigh_m = 0.2\nhalf_period_s = 8\nhalf_periods = 2\n";
        Mission::parse(text, "short").expect("mission")
    }

    fn config(flavour: Flavour, law: ControlLaw) -> WorldConfig {
        WorldConfig {
            flavour,
            feedback: Feedback::Rangefinder,
            mission: short_square(),
            controller: ControllerConfig { law, ..Default::default() },
            vehicle: VehicleParams::default(),
            wall_north_m: 3.0,
            faults: FaultPlan::default(),
            seed: 11,
            keep_delay_bins: 0,
        }
    }

    #[test]
    fn both_flavours_fly_a_rangefinder_square_and_the_tracking_law_beats_the_paper_law() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let paper = run_world(&config(flavour, ControlLaw::Paper), None, |_| {}).expect("run");
            let tracking =
                run_world(&config(flavour, ControlLaw::Tracking), None, |_| {}).expect("run");
            for r in [&paper, &tracking] {
                assert_eq!(r.runner_state, RunnerState::Finished, "{flavour}");
                assert_eq!(r.wire_errors, 0);
                assert!(r.min_true_distance_m > ControllerConfig::default().min_distance_m);
            }
            let p = paper.metrics.square.expect("square");
            let t = tracking.metrics.square.expect("square");
            assert!(t.ss_error_mm < p.ss_error_mm, "{flavour}: tracking {t:?} vs paper {p:?}");
            assert!(t.rise_time_s < p.rise_time_s, "{flavour}: tracking {t:?} vs paper {p:?}");
            assert!(t.ss_error_mm < 3.0, "{flavour}: {t:?}");
        }
    }

    #[test]
    fn a_pilot_mode_change_aborts_the_mission_and_stops_the_setpoints() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let mut cfg = config(flavour, ControlLaw::Tracking);
            cfg.faults.pilot_takeover_s = Some(8.0);
            let r = run_world(&cfg, None, |_| {}).expect("run");
            assert_eq!(
                r.runner_state,
                RunnerState::Aborted(DisengageReason::ModeChanged),
                "{flavour}"
            );
            assert!(
                r.count_events(|e| *e == ControlEvent::Disengaged(DisengageReason::ModeChanged))
                    == 1
            );
            // nothing was flown after the takeover: the mock counted no setpoint applied after it
            let last_row = r.log.last().expect("rows");
            assert!(last_row.time_s < 8.0, "logged until {}", last_row.time_s);
        }
    }

    fn hold_at(distance_m: f64, secs: f64) -> Mission {
        let text = format!(
            "name = \"hold\"\n[[segment]]\nkind = \"hold\"\ndistance_m = {distance_m}\nduration_s = {secs}\n"
        );
        Mission::parse(&text, "hold").expect("mission")
    }

    /// The forged ramp: a peer at 200 Hz starting at the true 0.30 m, creeping 1 cm/s.
    fn forged_ramp(sender: (u8, u8)) -> ExtraFaults {
        ExtraFaults {
            forgers: vec![Forger {
                sender,
                start_s: 6.0,
                rate_hz: 200.0,
                creep_m_s: 0.01,
                optical: true,
            }],
            ..ExtraFaults::default()
        }
    }

    fn ramp_config(flavour: Flavour, controller: ControllerConfig) -> WorldConfig {
        WorldConfig {
            mission: hold_at(0.3, 20.0),
            controller,
            ..config(flavour, ControlLaw::Tracking)
        }
    }

    #[test]
    fn an_outside_peer_creeping_at_200_hz_is_counted_and_never_moves_the_vehicle() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let cfg = ramp_config(flavour, ControllerConfig::default());
            let r = run_world_with(&cfg, &forged_ramp((42, 158)), None, |_| {}).expect("run");
            assert_eq!(r.runner_state, RunnerState::Finished, "{flavour}");
            assert!(r.foreign.ranges > 3000, "{flavour}: {:?}", r.foreign);
            assert_eq!(r.implausible, None, "{flavour}: the real sensor stays plausible");
            // held 0.30 m as if the forger did not exist (the issue saw 0.01 m)
            assert!(r.min_true_distance_m > 0.285, "{flavour}: {}", r.min_true_distance_m);
        }
    }

    #[test]
    fn a_forger_spoofing_the_sensor_is_caught_by_the_vehicle_s_own_motion_and_held() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let cfg = ramp_config(flavour, ControllerConfig::default());
            let spoofed = forged_ramp((SYSTEM_ID, RANGEFINDER_COMPONENT_ID));
            let r = run_world_with(&cfg, &spoofed, None, |_| {}).expect("run");
            let verdict = r.implausible.expect("the creep is declared implausible");
            assert!(
                verdict.at.as_secs_f64() - 6.0 <= 1.0,
                "{flavour}: caught after {:.2} s",
                verdict.at.as_secs_f64() - 6.0
            );
            assert_eq!(
                r.count_events(|e| matches!(e, ControlEvent::SensorImplausible { .. })),
                1,
                "{flavour}"
            );
            let min = ControllerConfig::default().min_distance_m;
            assert!(r.min_true_distance_m > min, "{flavour}: {}", r.min_true_distance_m);
            assert!(r.min_commanded_true_distance_m > min, "{flavour}");
            // it held: a centimetre of creep at most reached the vehicle
            assert!(r.min_true_distance_m > 0.28, "{flavour}: {}", r.min_true_distance_m);
            assert!(r.log.iter().any(|row| row.mode == "hold:sensor-implausible"));
            // and the mission still ends with the hand-back
            assert_eq!(r.runner_state, RunnerState::Finished, "{flavour}");
        }
        // the same forger with the test switched off (bound far away) walks the vehicle in:
        // the check above is what stops it
        let off = ControllerConfig {
            plausibility_sigma: 100.0,
            plausibility_floor_m: 1.0,
            ..Default::default()
        };
        let cfg = ramp_config(Flavour::ArduPilot, off);
        let spoofed = forged_ramp((SYSTEM_ID, RANGEFINDER_COMPONENT_ID));
        let r = run_world_with(&cfg, &spoofed, None, |_| {}).expect("run");
        assert!(r.min_true_distance_m < 0.25, "without the check: {}", r.min_true_distance_m);
    }

    /// PX4 SIH's position estimate, seen on the real SITL: a slow wander (0.3 m over 20 s) and a
    /// 0.65 m jump in 2 s. Before the range guard, a point held in that frame truly went to 73 mm
    /// (the minimum is 80 mm). `sign` -1: the estimate moves away from the wall, so a point held in its frame truly
    /// moves into the wall; +1 the other way.
    fn wandering_estimate(sign: f64) -> [ExtraFaults; 2] {
        let shifts = |s: Vec<(f64, f64, f64)>| ExtraFaults {
            estimate_shifts: s.into_iter().map(|(a, d, m)| (a, d, sign * m)).collect(),
            ..ExtraFaults::default()
        };
        [shifts(vec![(4.0, 20.0, 0.3)]), shifts(vec![(7.0, 2.0, 0.65)])]
    }

    #[test]
    fn a_position_estimate_that_wanders_or_jumps_never_carries_the_vehicle_inside_the_minimum() {
        let min = ControllerConfig::default().min_distance_m;
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            for law in [ControlLaw::Tracking, ControlLaw::Paper] {
                for sign in [-1.0, 1.0] {
                    for (k, extra) in wandering_estimate(sign).iter().enumerate() {
                        let what = format!("{flavour} {law:?} sign {sign} case {k}");
                        let cfg =
                            WorldConfig { mission: hold_at(0.12, 20.0), ..config(flavour, law) };
                        let r = run_world_with(&cfg, extra, None, |_| {}).expect("run");
                        assert!(r.min_true_distance_m > min, "{what}: {}", r.min_true_distance_m);
                        // a target in a frame that moves 0.33 m/s is off by that motion over the
                        // age of the reading it came from and of the setpoint the autopilot still
                        // flies (about 80 ms here: 3 cm); the vehicle itself stays outside
                        let slack_m = if k == 1 { 0.03 } else { 0.0 };
                        assert!(
                            r.min_commanded_true_distance_m > min - slack_m,
                            "{what}: commanded {}",
                            r.min_commanded_true_distance_m
                        );
                        assert_eq!(r.runner_state, RunnerState::Finished, "{what}");
                    }
                }
            }
        }
    }

    #[test]
    fn an_impostor_autopilot_heartbeating_first_is_ignored() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let extra = ExtraFaults { impostor_autopilot: true, ..ExtraFaults::default() };
            let r = run_world_with(&config(flavour, ControlLaw::Tracking), &extra, None, |_| {})
                .expect("run");
            assert_eq!(r.runner_state, RunnerState::Finished, "{flavour}");
            assert!(r.foreign.autopilots >= 10, "{flavour}: {:?}", r.foreign);
            assert_eq!(r.counters.wrong_target, 0, "{flavour}: every setpoint went to sysid 1");
        }
    }

    #[test]
    fn on_request_streams_are_requested_and_the_mission_flies_the_same_way() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let extra = ExtraFaults { streams_on_request: true, ..ExtraFaults::default() };
            let r = run_world_with(&config(flavour, ControlLaw::Tracking), &extra, None, |_| {})
                .expect("run");
            assert_eq!(r.runner_state, RunnerState::Finished, "{flavour}");
            let sq = r.metrics.square.expect("square");
            assert!(sq.ss_error_mm < 3.0, "{flavour}: {sq:?}");
        }
    }

    #[test]
    fn an_abort_hands_back_within_a_second_and_stops_the_setpoints() {
        for flavour in [Flavour::ArduPilot, Flavour::Px4] {
            let extra = ExtraFaults { abort_s: Some(6.0), ..ExtraFaults::default() };
            let r = run_world_with(&config(flavour, ControlLaw::Tracking), &extra, None, |_| {})
                .expect("run");
            let latency = r.release_latency_s.expect("mode changed");
            assert!(latency <= 1.0, "{flavour}: hand-back after {latency} s");
            assert!(
                matches!(r.release, ReleaseStatus::Confirmed { after_s } if after_s <= 2.0),
                "{flavour}: {:?}",
                r.release
            );
            let hold = propsonar_autopilot::modes::hold_custom_mode(flavour);
            assert_eq!(r.mode_changes.last().map(|m| m.1), Some(hold), "{flavour}");
            assert!(r.log.last().expect("rows").time_s < 6.0);
        }
    }
}
