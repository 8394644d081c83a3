//! The wall-hold controller: a thin composition of small state machines, each in its own file
//! under `wall_hold/`: engagement, odometry (wall axis, latency compensation), the wall estimate,
//! the paper and tracking laws, and the safety layer every setpoint passes through.
//!
//! Coordinates: a fixed wall-normal axis latched from the heading at start; `forward` is the
//! vehicle's LOCAL_NED position projected on it (towards the wall), `lateral` the right-hand axis.

mod engagement;
mod odometry;
mod paper;
mod safety;
mod tracking;
mod wall_estimate;

use propsonar_time::{duration_from_secs_f64, Duration, Instant};

use super::config::{ConfigError, ControlLaw, ControllerConfig, OutputKind};
use super::events::{EventQueue, HoldReason, TimedEvent};
use super::inputs::{LocalPosition, RangeSample, Target, VehicleStatus};
use super::plausibility::Implausible;
use super::setpoint::{Setpoint, SetpointKind};

pub use engagement::EngageState;
use engagement::{Engagement, Transition};
use odometry::{Axis, Odometry};
use paper::PaperLaw;
use safety::{HoldInputs, SafetyLayer};
use tracking::TrackingLaw;
use wall_estimate::{RangeContext, WallEstimate};

/// Estimates are offered to the plausibility test only while LOCAL_POSITION_NED is this fresh:
/// three missed messages at 20 Hz. With stale odometry (a link drop) the implied wall drifts with
/// the vehicle's unseen motion, which says nothing about the sensor.
const PLAUSIBILITY_MAX_ODOMETRY_AGE: Duration = Duration::from_millis(150);

/// The wall-hold controller. Feed it with `handle_*`, poll setpoints at the control rate.
#[derive(Debug)]
pub struct WallHoldController {
    config: ControllerConfig,
    /// `config.sensor_latency_s`, converted once.
    sensor_latency: Duration,
    /// `config.estimate_stale_s`, converted once: how old the range guard's readings may be.
    range_max_age: Duration,
    engagement: Engagement,
    target: Option<Target>,
    status: Option<VehicleStatus>,
    odometry: Odometry,
    wall: WallEstimate,
    tracking: TrackingLaw,
    paper: PaperLaw,
    safety: SafetyLayer,
    events: EventQueue,
}

impl WallHoldController {
    /// A controller in `Idle`; fails if the configuration is invalid.
    pub fn new(config: ControllerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(WallHoldController {
            sensor_latency: duration_from_secs_f64(config.sensor_latency_s),
            range_max_age: duration_from_secs_f64(config.estimate_stale_s),
            engagement: Engagement::new(),
            target: None,
            status: None,
            odometry: Odometry::default(),
            wall: WallEstimate::new(&config, config.law == ControlLaw::Tracking),
            tracking: TrackingLaw::new(&config),
            paper: PaperLaw::new(config.paper_kp),
            safety: SafetyLayer::new(&config),
            events: EventQueue::default(),
            config,
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn state(&self) -> EngageState {
        self.engagement.state()
    }

    /// The target wall distance from now on.
    pub fn set_target(&mut self, target: Target) {
        self.target = Some(target);
    }

    /// Starts commanding: latches the wall axis from the current heading and streams holds until
    /// the autopilot is armed and in its companion mode.
    pub fn start(&mut self, now: Instant) {
        if !self.engagement.start(now, &mut self.events) {
            return;
        }
        let relatched = self.odometry.relatch();
        self.on_axis(relatched);
        self.safety.forget_hold();
        self.tracking.reset_reference();
        self.paper.reset();
        if let Some(status) = self.status {
            self.handle_status(now, status);
        }
    }

    /// Stops commanding.
    pub fn stop(&mut self, now: Instant) {
        self.engagement.stop(now, &mut self.events);
    }

    /// HEARTBEAT: arming and mode. Leaving the companion mode or disarming while active disengages.
    pub fn handle_status(&mut self, now: Instant, status: VehicleStatus) {
        self.status = Some(status);
        let transition = self.engagement.handle_status(now, status, &mut self.events);
        if transition == Some(Transition::Engaged) {
            self.tracking.engage();
        }
    }

    /// LOCAL_POSITION_NED.
    pub fn handle_position(&mut self, now: Instant, fix: LocalPosition) {
        let relatched = self.odometry.handle_position(now, fix);
        self.on_axis(relatched);
    }

    /// ATTITUDE: heading (rad, NED yaw).
    pub fn handle_attitude(&mut self, _now: Instant, yaw_rad: f64) {
        let relatched = self.odometry.handle_attitude(yaw_rad);
        self.on_axis(relatched);
    }

    /// A wall-distance estimate. Rejected when not finite, of low quality, or (tracking) an outlier.
    pub fn handle_range(&mut self, now: Instant, sample: RangeSample) {
        let context = RangeContext {
            forward_m: self.odometry.forward_at(now - self.sensor_latency),
            odometry_fresh: self
                .odometry
                .position_age(now)
                .is_some_and(|age| age <= PLAUSIBILITY_MAX_ODOMETRY_AGE),
            speed_m_s: self.odometry.speed_along_axis_m_s(),
        };
        if let Some(accepted) = self.wall.handle_range(now, sample, context, &mut self.events) {
            if accepted.reacquired {
                self.tracking.reset_reference();
            }
            self.paper.estimate_arrived();
        }
    }

    /// Set once the wall sensor was declared implausible (latched: the controller holds from then
    /// on and never moves towards the wall again).
    pub fn implausible(&self) -> Option<Implausible> {
        self.wall.implausible()
    }

    /// Largest drift/bound ratio of the plausibility test so far (1 = trip), and when (`None`
    /// before any judged window).
    pub fn plausibility_peak(&self) -> (f64, Option<Instant>) {
        self.wall.plausibility_peak()
    }

    /// The controller's current wall-distance estimate (m), for logs.
    pub fn distance_estimate_m(&self, now: Instant) -> Option<f64> {
        match self.config.law {
            ControlLaw::Paper => self.wall.accepted().map(|a| a.distance_m),
            ControlLaw::Tracking => {
                Some(self.wall.filtered_wall_m(now)? - self.odometry.forward_now(now)?)
            }
        }
    }

    /// Next event, oldest first.
    pub fn poll_event(&mut self) -> Option<TimedEvent> {
        self.events.pop()
    }

    /// The setpoint to send now, if any. Call at the control rate (10-50 Hz). The tracking law and
    /// velocity outputs produce one every call; the paper law with position output one per accepted
    /// estimate (and one per change of hold state); callers that must stream (PX4) repeat the last.
    pub fn poll_setpoint(&mut self, now: Instant) -> Option<Setpoint> {
        if !self.engagement.is_commanding() {
            return None;
        }
        let relatched = self.odometry.ensure_axis()?;
        self.on_axis(relatched);
        let axis = self.odometry.axis()?;
        let position_age = self.odometry.position_age(now)?;
        let forward_now = self.odometry.forward_now(now)?;
        let dt_s = self.tracking.tick(now);

        let tracking = self.config.law == ControlLaw::Tracking;
        let hold_reason = self.safety.hold_reason(HoldInputs {
            priming: self.engagement.state() == EngageState::Priming,
            implausible: self.wall.implausible().is_some(),
            position_age,
            estimate_age: self.wall.accepted().map(|a| now - a.at),
            wall_known: !tracking || self.wall.filtered_wall_m(now).is_some(),
        });
        if let Some(reason) = hold_reason {
            let range_wall_m = self.wall.range_wall_m(now, self.range_max_age);
            let point_m =
                self.safety.hold_point_m(now, reason, forward_now, range_wall_m, &mut self.events);
            self.tracking.reset_reference();
            return Some(self.finish(now, axis, point_m, forward_now, 0.0, Some(reason)));
        }
        if self.safety.exit_hold(now, &mut self.events) {
            self.tracking.reset_reference();
            self.paper.reset();
        }
        match self.config.law {
            ControlLaw::Tracking => {
                let target = self.clamped_target(now);
                let wall_m = self.wall.filtered_wall_m(now)?;
                let (command_m, feedforward_m_s) =
                    self.tracking.command(dt_s, wall_m, target, forward_now);
                Some(self.finish(now, axis, command_m, forward_now, feedforward_m_s, None))
            }
            ControlLaw::Paper => {
                if self.paper.take_fresh() {
                    let a = self.wall.accepted()?;
                    let target_m = self.clamped_target(now).distance_m;
                    // x_c = Kp (x_t - x_p): from where the vehicle was when the estimate was taken
                    self.paper.correct(target_m, a.distance_m, a.forward_m.unwrap_or(forward_now));
                } else if self.config.output == OutputKind::Position && !self.safety.hold_changed()
                {
                    return None;
                }
                let command_m = self.paper.command_m().unwrap_or(forward_now);
                Some(self.finish(now, axis, command_m, forward_now, 0.0, None))
            }
        }
    }

    /// A new wall axis voids the wall estimate measured on the old one.
    fn on_axis(&mut self, relatched: bool) {
        if relatched {
            self.wall.reset();
        }
    }

    /// The mission's target (else hold the last estimate, else the minimum), clamped.
    fn clamped_target(&mut self, now: Instant) -> Target {
        let accepted = self.wall.accepted();
        let target = self.target.or_else(|| accepted.map(|a| Target::hold_at(a.distance_m)));
        let target = target.unwrap_or(Target::hold_at(self.config.min_distance_m));
        self.safety.clamp_target(now, target, &mut self.events)
    }

    /// The safety layer's limits, then the output conversion. The minimum distance is kept from
    /// the nearer of the wall the estimate believes and the one the newest readings show in the
    /// current frame (the range guard), so a position estimate that jumps towards the wall's side
    /// cannot carry a command inside it before the wall filter has caught up.
    fn finish(
        &mut self,
        now: Instant,
        axis: Axis,
        command_m: f64,
        forward_now: f64,
        feedforward_m_s: f64,
        hold: Option<HoldReason>,
    ) -> Setpoint {
        let range_wall_m = self.wall.range_wall_m(now, self.range_max_age);
        let safe_wall_m = match (self.wall.safe_wall_m(now), range_wall_m) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let (command_m, feedforward_m_s) = self.safety.limit_position(
            now,
            command_m,
            forward_now,
            feedforward_m_s,
            safe_wall_m,
            &mut self.events,
        );
        let commanded_distance_m = self.wall.reported_wall_m(now).map(|w| w - command_m);
        let kind = match self.config.output {
            OutputKind::Position => {
                let target_ned_m = axis.point(command_m);
                let now_ned = self.odometry.position_ned_now(now);
                let delta = [
                    target_ned_m[0] - now_ned[0],
                    target_ned_m[1] - now_ned[1],
                    target_ned_m[2] - now_ned[2],
                ];
                SetpointKind::Position { body_offset_m: axis.body_from_ned(delta), target_ned_m }
            }
            OutputKind::Velocity => {
                let requested_m_s =
                    self.config.velocity_gain_per_s * (command_m - forward_now) + feedforward_m_s;
                let forward_m_s = self.safety.limit_speed(now, requested_m_s, &mut self.events);
                let velocity_ned_m_s = [forward_m_s * axis.cos, forward_m_s * axis.sin, 0.0];
                SetpointKind::Velocity { forward_m_s, velocity_ned_m_s }
            }
        };
        Setpoint { kind, yaw_rad: axis.yaw_rad, commanded_distance_m, hold }
    }
}
