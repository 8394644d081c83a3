//! The in-process SITL world on a virtual clock: mock autopilot + vehicle, wall sensors and the
//! companion core, wired through real MAVLink frames, with fault injection (sensor stalls,
//! outlier readings, link drops, a pilot taking over). Runs much faster than real time.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use propsonar_dialect::MavHeader;

use super::mock_autopilot::{MockAutopilot, SetpointCounters};
use super::sensor::{RangefinderSensor, SensorReading, WallSensor};
use super::vehicle::{Vehicle, VehicleParams};
use super::wire::WirePipe;
use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::modes::Flavour;
use propsonar_autopilot::session::SessionConfig;
use propsonar_control::mission::{LogRow, Mission, MissionMetrics, RunnerState};
use propsonar_control::{ConfigError, ControlEvent, ControllerConfig, TimedEvent};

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

/// Runs one mission to the end in the virtual-clock world. `acoustic` is the acoustic sensor
/// (required for `Feedback::Acoustic`); the rangefinder always runs, as the paper's reference.
pub fn run_world(
    config: &WorldConfig,
    acoustic: Option<Box<dyn WallSensor>>,
    mut progress: impl FnMut(f64),
) -> Result<WorldResult, ConfigError> {
    let start_north = config.wall_north_m - config.mission.initial_distance_m();
    let vehicle =
        Vehicle::new(config.vehicle, [start_north, 0.0, -1.5], 0.0, config.seed ^ 0x5eed_0001);
    let mut autopilot = MockAutopilot::new(config.flavour, SYSTEM_ID, vehicle);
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
                let mt = companion.runner().mission_time_s(now);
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
            companion.tick(now, Some(d));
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
            if companion.done() && !autopilot.in_companion_mode() {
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
}
