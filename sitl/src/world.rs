//! The in-process SITL world on a virtual clock: mock autopilot + vehicle, wall sensors and the
//! companion core, wired through real MAVLink frames, with fault injection (sensor stalls,
//! outlier readings, link drops, a pilot taking over; and for the fault campaign forged sensors,
//! an impostor autopilot, wind gusts, a mission abort and on-request streams). Runs much faster
//! than real time.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use propsonar_dialect::MavHeader;

use super::mock_autopilot::{MockAutopilot, SetpointCounters, StreamPolicy};
use super::sensor::{RangefinderSensor, SensorReading, WallSensor};
use super::vehicle::Guidance;
use super::vehicle::{Vehicle, VehicleParams};
use super::wire::WirePipe;
use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::modes::Flavour;
use propsonar_autopilot::session::{ForeignCounters, ReleaseStatus, SessionConfig};
use propsonar_control::mission::{LogRow, Mission, MissionMetrics, RunnerState};
use propsonar_control::Implausible;
use propsonar_control::{ConfigError, ControlEvent, ControllerConfig, Instant, TimedEvent};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavDistanceSensor, MavMessage, MavModeFlag, MavSensorOrientation, MavState,
    MavType, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA,
};

/// World step (s): 200 Hz is fine for the message timing; physics steps inside the autopilot.
pub const WORLD_DT_S: f64 = 0.005;
/// Control tick rate of the companion (Hz).
pub const CONTROL_RATE_HZ: f64 = 20.0;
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
    /// The companion is told to stop (SIGINT / SIGTERM) at this time.
    pub abort_s: Option<f64>,
    /// Another vehicle's autopilot (sysid 2) heartbeats from the start, before ours.
    pub impostor_autopilot: bool,
}

impl FaultPlan {
    fn in_window(windows: &[(f64, f64)], t: f64) -> bool {
        windows.iter().any(|&(a, d)| t >= a && t < a + d)
    }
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

/// Distance history for the sensors' frames.
#[derive(Debug, Default)]
struct Track {
    samples: VecDeque<(f64, f64)>,
}

impl Track {
    fn push(&mut self, t: f64, d: f64) {
        self.samples.push_back((t, d));
        while self.samples.len() > 2 && self.samples[1].0 < t - 1.0 {
            self.samples.pop_front();
        }
    }
    fn at(&self, t: f64) -> f64 {
        let mut prev = None;
        for &(ti, di) in &self.samples {
            if ti >= t {
                return match prev {
                    Some((t0, d0)) if ti > t0 => d0 + (di - d0) * (t - t0) / (ti - t0),
                    _ => di,
                };
            }
            prev = Some((ti, di));
        }
        prev.map_or(0.0, |p| p.1)
    }
}

struct SensorSlot {
    sensor: Box<dyn WallSensor>,
    component_id: u8,
    next_due_s: f64,
    frame_start_s: f64,
    feedback: bool,
    pipe: WirePipe,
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

/// Runs one mission to the end in the virtual-clock world. `acoustic` is the acoustic sensor
/// (required for `Feedback::Acoustic`); the rangefinder always runs, as the paper's reference.
pub fn run_world(
    config: &WorldConfig,
    acoustic: Option<Box<dyn WallSensor>>,
    progress: impl FnMut(f64),
) -> Result<WorldResult, ConfigError> {
    run_world_with(config, &ExtraFaults::default(), acoustic, progress)
}

/// [`run_world`] with the fault campaign's extra faults.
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
    let mut autopilot = MockAutopilot::new(config.flavour, SYSTEM_ID, vehicle).with_streams(policy);
    let mut forger_pipes: Vec<(WirePipe, f64)> =
        extra.forgers.iter().map(|f| (WirePipe::new(), f.start_s)).collect();
    let mut impostor_pipe = WirePipe::new();
    let mut next_impostor_s = 0.0;
    let mut min_commanded_true = f64::INFINITY;
    let mut release_requested_s: Option<f64> = None;
    let mut release_latency_s = None;
    let mut aborted = false;
    let settle_release = extra != &ExtraFaults::default();
    let session = SessionConfig { system_id: SYSTEM_ID, ..SessionConfig::default() };
    let mut companion = CompanionCore::new(
        config.mission.clone(),
        config.controller.clone(),
        session,
        config.feedback,
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x0071_1e75);
    let mut sensors = vec![SensorSlot {
        sensor: Box::new(RangefinderSensor::new(config.seed ^ 0x0a5e_7000)),
        component_id: RANGEFINDER_COMPONENT_ID,
        next_due_s: 0.0,
        frame_start_s: 0.0,
        feedback: config.feedback == Feedback::Rangefinder,
        pipe: WirePipe::new(),
    }];
    if let Some(sensor) = acoustic {
        sensors.push(SensorSlot {
            sensor,
            component_id: ACOUSTIC_COMPONENT_ID,
            next_due_s: 0.0,
            frame_start_s: 0.0,
            feedback: config.feedback == Feedback::Acoustic,
            pipe: WirePipe::new(),
        });
    }
    let mut to_companion = WirePipe::new();
    let mut to_autopilot = WirePipe::new();
    let mut track = Track::default();
    let mut events = Vec::new();
    let mut delay_series = Vec::new();
    let mut min_true = f64::INFINITY;
    let truth = |ap: &MockAutopilot| config.wall_north_m - ap.vehicle().position_ned_m()[0];
    let max_s = config.mission.duration_s() + 2.0 * MARGIN_S;
    let tick_period = 1.0 / CONTROL_RATE_HZ;
    let mut next_tick = 0.0;
    let mut now = 0.0;
    let mut taken_over = false;
    while now < max_s {
        now += WORLD_DT_S;
        autopilot.advance(now);
        let d = truth(&autopilot);
        min_true = min_true.min(d);
        track.push(now, d);
        if let Some(t) = config.faults.pilot_takeover_s {
            if !taken_over && now >= t {
                taken_over = true;
                autopilot.pilot_takes_over(now);
            }
        }
        let gust: f64 = extra
            .gusts
            .iter()
            .filter(|&&(a, d, _)| now >= a && now < a + d)
            .map(|&(_, _, g)| g)
            .sum();
        autopilot.vehicle_mut().set_gust([gust, 0.0, 0.0]);
        if let Guidance::Position { target_ned_m } = autopilot.vehicle().guidance() {
            let error_north = autopilot.vehicle().ekf_error_m()[0];
            min_commanded_true =
                min_commanded_true.min(config.wall_north_m - (target_ned_m[0] - error_north));
        }
        if extra.impostor_autopilot && now >= next_impostor_s {
            // heartbeats before ours (t = 0) and at 1 Hz, from another vehicle's autopilot
            next_impostor_s = now + 1.0;
            let header = MavHeader {
                system_id: u32::from(IMPOSTOR_SYSTEM_ID),
                component_id: 1,
                sequence: 0,
            };
            if let Some((h, m)) = impostor_pipe.carry(header, &impostor_heartbeat()) {
                companion.handle_message(now, &h, &m);
            }
        }
        for (f, (pipe, next_s)) in extra.forgers.iter().zip(forger_pipes.iter_mut()) {
            while now + 1e-9 >= *next_s {
                *next_s += 1.0 / f.rate_hz;
                let forged_m = d + f.creep_m_s * (now - f.start_s);
                let msg = forged_message(f, (now * 1000.0) as u32, forged_m);
                let header = MavHeader {
                    system_id: u32::from(f.sender.0),
                    component_id: f.sender.1,
                    sequence: 0,
                };
                if let Some((h, m)) = pipe.carry(header, &msg) {
                    companion.handle_message(now, &h, &m);
                }
            }
        }
        if let Some(t) = extra.abort_s {
            if !aborted && now >= t {
                aborted = true;
                if !companion.done() {
                    release_requested_s = Some(now);
                }
                companion.release(now);
            }
        }
        if release_latency_s.is_none() {
            if let Some(t0) = release_requested_s {
                if !autopilot.in_companion_mode() {
                    release_latency_s = Some(now - t0);
                }
            }
        }
        let link_down = FaultPlan::in_window(&config.faults.link_drops, now);
        while let Some(msg) = autopilot.poll_transmit() {
            if link_down {
                continue;
            }
            if let Some((h, m)) = to_companion.carry(autopilot.header(0), &msg) {
                companion.handle_message(now, &h, &m);
            }
        }
        for slot in &mut sensors {
            if now + 1e-9 < slot.next_due_s {
                continue;
            }
            // frames keep their own pace (a sensor's sample clock), whatever the world step
            let t0 = slot.frame_start_s;
            slot.frame_start_s = slot.next_due_s;
            slot.next_due_s += slot.sensor.period_s();
            let speed = autopilot.vehicle().speed_m_s();
            let reading = slot.sensor.measure(t0, now, &|t| track.at(t), speed);
            if config.keep_delay_bins > 0 {
                let mt = companion.runner().mission_time_s(Instant::from_secs_f64(now));
                if mt >= 0.0 && mt.is_finite() {
                    if let Some(mut series) = slot.sensor.delay_series() {
                        series.truncate(config.keep_delay_bins);
                        delay_series.push((mt, d, series));
                    }
                }
            }
            let Some(mut reading) = reading else { continue };
            if slot.feedback {
                if FaultPlan::in_window(&config.faults.sensor_stalls, now) {
                    continue;
                }
                if rng.gen::<f64>() < config.faults.outlier_probability {
                    reading = SensorReading {
                        distance_m: rng.gen_range(0.05..1.0),
                        quality: 95,
                        ..reading
                    };
                }
            }
            let msg = slot.sensor.message((now * 1000.0) as u32, &reading);
            let header = MavHeader {
                system_id: u32::from(SYSTEM_ID),
                component_id: slot.component_id,
                sequence: 0,
            };
            if let Some((h, m)) = slot.pipe.carry(header, &msg) {
                companion.handle_message(now, &h, &m);
            }
        }
        if now + 1e-9 >= next_tick {
            next_tick += tick_period;
            let was_done = companion.done();
            companion.tick(now, Some(d));
            if !was_done && companion.done() && autopilot.in_companion_mode() {
                release_requested_s.get_or_insert(now);
            }
            while let Some(ev) = companion.runner_mut().controller_mut().poll_event() {
                events.push(ev);
            }
            while let Some(msg) = companion.poll_transmit() {
                if link_down {
                    continue;
                }
                if let Some((h, m)) = to_autopilot.carry(companion.session().header(), &msg) {
                    autopilot.handle_message(now, &h, &m);
                }
            }
            progress(now / max_s);
            // campaign runs also wait for the hand-back's HEARTBEAT confirmation
            let settled = !settle_release || companion.release_settled();
            if companion.done() && !autopilot.in_companion_mode() && settled {
                break;
            }
        }
    }
    let wire_errors = to_companion.errors
        + to_autopilot.errors
        + sensors.iter().map(|s| s.pipe.errors).sum::<u64>();
    let runner = companion.runner();
    Ok(WorldResult {
        log: runner.log().to_vec(),
        metrics: runner.metrics(),
        runner_state: runner.state(),
        events,
        counters: autopilot.counters(),
        min_true_distance_m: min_true,
        mode_changes: autopilot.mode_changes().to_vec(),
        wire_errors,
        delay_series,
        simulated_s: now,
        setpoints_sent: companion.session().sent_setpoints(),
        min_commanded_true_distance_m: min_commanded_true,
        plausibility_peak: {
            let (ratio, at) = runner.controller().plausibility_peak();
            (ratio, at.map_or(f64::NAN, Instant::as_secs_f64))
        },
        implausible: runner.controller().implausible(),
        foreign: companion.session().foreign(),
        release: companion.session().release_status(),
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
