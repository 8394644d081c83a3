//! Sans-IO mission runner: owns the wall-hold controller, gives it the mission's target at each
//! control tick, logs a `LogRow` per tick and computes the metrics at the end.
//!
//! Mission time 0 is the moment the controller engages (autopilot armed and in GUIDED/OFFBOARD).

use propsonar_time::Instant;

use crate::{
    ConfigError, ControllerConfig, DisengageReason, EngageState, HoldReason, LocalPosition,
    RangeSample, Setpoint, Target, VehicleStatus, WallHoldController,
};

use super::log::LogRow;
use super::metrics::{mission_metrics, MissionMetrics};
use super::segments::Mission;

/// Where a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunnerState {
    /// Waiting for the controller to engage.
    Engaging,
    /// Mission clock running.
    Running,
    /// Mission complete.
    Finished,
    /// The controller disengaged before the end (pilot took over, disarm, failsafe).
    Aborted(DisengageReason),
}

/// Runs one mission against one controller.
#[derive(Debug)]
pub struct MissionRunner {
    mission: Mission,
    controller: WallHoldController,
    engaged_at: Option<Instant>,
    state: RunnerState,
    last_range: Option<RangeSample>,
    last_rangefinder_m: Option<f64>,
    log: Vec<LogRow>,
}

fn hold_name(reason: HoldReason) -> &'static str {
    match reason {
        HoldReason::NoEstimate => "hold:no-estimate",
        HoldReason::EstimateStale => "hold:estimate-stale",
        HoldReason::PositionStale => "hold:position-stale",
        HoldReason::Priming => "priming",
        HoldReason::SensorImplausible => "hold:sensor-implausible",
    }
}

fn state_name(state: EngageState) -> &'static str {
    match state {
        EngageState::Idle => "idle",
        EngageState::Priming => "priming",
        EngageState::Active => "active",
        EngageState::Disengaged(DisengageReason::ModeChanged) => "disengaged:mode-changed",
        EngageState::Disengaged(DisengageReason::Disarmed) => "disengaged:disarmed",
        EngageState::Disengaged(DisengageReason::Stopped) => "disengaged:stopped",
    }
}

impl MissionRunner {
    pub fn new(mission: Mission, config: ControllerConfig) -> Result<Self, ConfigError> {
        Ok(MissionRunner {
            mission,
            controller: WallHoldController::new(config)?,
            engaged_at: None,
            state: RunnerState::Engaging,
            last_range: None,
            last_rangefinder_m: None,
            log: Vec::new(),
        })
    }

    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    pub fn controller(&self) -> &WallHoldController {
        &self.controller
    }

    pub fn controller_mut(&mut self) -> &mut WallHoldController {
        &mut self.controller
    }

    pub fn state(&self) -> RunnerState {
        self.state
    }

    /// Starts engaging (the controller primes until the autopilot hands over).
    pub fn start(&mut self, now: Instant) {
        self.controller.set_target(Target::hold_at(self.mission.initial_distance_m()));
        self.controller.start(now);
    }

    /// Mission time at `now` (s; minus infinity before engagement).
    pub fn mission_time_s(&self, now: Instant) -> f64 {
        self.engaged_at.map_or(f64::NEG_INFINITY, |t0| (now - t0).as_secs_f64())
    }

    /// The feedback sensor's estimate.
    pub fn handle_range(&mut self, now: Instant, sample: RangeSample) {
        self.last_range = Some(sample);
        self.controller.handle_range(now, sample);
    }

    /// A reference-only rangefinder reading (logged, judged by the metrics when there is no truth).
    pub fn handle_rangefinder(&mut self, _now: Instant, distance_m: f64) {
        self.last_rangefinder_m = Some(distance_m);
    }

    pub fn handle_position(&mut self, now: Instant, fix: LocalPosition) {
        self.controller.handle_position(now, fix);
    }

    pub fn handle_attitude(&mut self, now: Instant, yaw_rad: f64) {
        self.controller.handle_attitude(now, yaw_rad);
    }

    pub fn handle_status(&mut self, now: Instant, status: VehicleStatus) {
        self.controller.handle_status(now, status);
        self.update_state(now);
    }

    fn update_state(&mut self, now: Instant) {
        match (self.state, self.controller.state()) {
            (RunnerState::Engaging, EngageState::Active) => {
                self.engaged_at = Some(now);
                self.state = RunnerState::Running;
                tracing::info!(t_s = now.as_secs_f64(), mission = %self.mission.name, "mission started");
            }
            (RunnerState::Engaging | RunnerState::Running, EngageState::Disengaged(reason)) => {
                self.state = RunnerState::Aborted(reason);
                tracing::warn!(t_s = now.as_secs_f64(), ?reason, mission = %self.mission.name, "mission aborted");
            }
            _ => {}
        }
    }

    /// One control tick: sets the target, polls the controller, logs. `truth_m` is the true wall
    /// distance when the caller knows it (simulation).
    pub fn tick(&mut self, now: Instant, truth_m: Option<f64>) -> Option<Setpoint> {
        self.update_state(now);
        let t = self.mission_time_s(now);
        if self.state == RunnerState::Running && t >= self.mission.duration_s() {
            self.state = RunnerState::Finished;
            self.controller.stop(now);
            tracing::info!(t_s = now.as_secs_f64(), mission = %self.mission.name, "mission finished");
        }
        let target = if self.state == RunnerState::Running {
            self.mission.target_at(t)
        } else {
            Target::hold_at(self.mission.initial_distance_m())
        };
        if self.state == RunnerState::Running || self.state == RunnerState::Engaging {
            self.controller.set_target(target);
        }
        let setpoint = self.controller.poll_setpoint(now);
        if matches!(self.state, RunnerState::Engaging | RunnerState::Running) {
            let mode = match (self.controller.state(), setpoint.and_then(|s| s.hold)) {
                (_, Some(reason)) => hold_name(reason),
                (state, None) => state_name(state),
            };
            self.log.push(LogRow {
                time_s: if t.is_finite() { t } else { -1.0 },
                target_m: target.distance_m,
                estimate_m: self.last_range.map(|r| r.distance_m),
                quality: self.last_range.map(|r| r.quality),
                truth_m,
                rangefinder_m: self.last_rangefinder_m,
                setpoint_forward: setpoint.map(|s| s.forward_value()),
                commanded_distance_m: setpoint.and_then(|s| s.commanded_distance_m),
                mode: mode.to_string(),
            });
        }
        setpoint
    }

    pub fn log(&self) -> &[LogRow] {
        &self.log
    }

    /// The paper's metrics over the rows logged so far (mission time >= 0).
    pub fn metrics(&self) -> MissionMetrics {
        mission_metrics(&self.mission, &self.log)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SetpointKind;

    /// Runs a short step mission against an ideal position-following vehicle with a perfect
    /// sensor: the run finishes, the log covers it, the step rises.
    #[test]
    fn runs_a_mission_to_the_end_and_logs_every_tick() {
        let text = "name = \"t\"\ninitial_distance_m = 0.2\n[[segment]]\nkind = \"step\"\ndistance_m = 0.15\nduration_s = 10\n";
        let mission = Mission::parse(text, "t").expect("mission");
        let mut r = MissionRunner::new(mission, ControllerConfig::default()).expect("runner");
        let wall = 1.0;
        let mut north = 0.8;
        let mut target = north;
        r.handle_attitude(Instant::ZERO, 0.0);
        r.handle_position(
            Instant::ZERO,
            LocalPosition { position_ned_m: [north, 0.0, -1.0], velocity_ned_m_s: [0.0; 3] },
        );
        r.start(Instant::ZERO);
        let dt = 0.05;
        let mut now = 0.0;
        while now < 15.0 && !matches!(r.state(), RunnerState::Finished) {
            now += dt;
            let v = (target - north) / 0.5;
            north += v * dt;
            let at = Instant::from_secs_f64(now);
            r.handle_position(
                at,
                LocalPosition {
                    position_ned_m: [north, 0.0, -1.0],
                    velocity_ned_m_s: [v, 0.0, 0.0],
                },
            );
            r.handle_range(
                at,
                RangeSample { distance_m: wall - north, quality: 90, variance_m2: None },
            );
            // the autopilot hands over after 1 s
            r.handle_status(at, VehicleStatus { armed: true, companion_mode: now > 1.0 });
            if let Some(sp) = r.tick(at, Some(wall - north)) {
                if let SetpointKind::Position { body_offset_m, .. } = sp.kind {
                    target = north + body_offset_m[0];
                }
            }
        }
        assert_eq!(r.state(), RunnerState::Finished);
        let rows = r.log().iter().filter(|row| row.time_s >= 0.0).count();
        assert!((195..=202).contains(&rows), "{rows} rows");
        let m = r.metrics();
        let sq = m.square.expect("a step window");
        assert_eq!(sq.steps_not_risen, 0);
        assert!(sq.ss_error_mm < 1.0, "{sq:?}");
        assert!(m.min_distance_m.expect("truth") > 0.145);
    }
}
