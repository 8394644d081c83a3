//! The wall-hold controller state machine: engagement (idle, priming, active, disengaged), the
//! paper and tracking control laws, and the safety layer every setpoint passes through.
//!
//! Coordinates: a fixed wall-normal axis latched from the heading at start; `forward` is the
//! vehicle's LOCAL_NED position projected on it (towards the wall), `lateral` the right-hand axis.

use std::collections::VecDeque;

use propsonar_time::{duration_from_secs_f64, Duration, Instant};

use super::config::{ConfigError, ControlLaw, ControllerConfig, OutputKind};
use super::events::{ControlEvent, DisengageReason, HoldReason, RejectReason, TimedEvent};
use super::inputs::{LocalPosition, RangeSample, Target, VehicleStatus};
use super::plausibility::{Implausible, PlausibilityMonitor, PlausibilityParams};
use super::setpoint::{Setpoint, SetpointKind};
use super::wall_filter::{WallFilter, WallFilterParams, WallUpdate};

/// Odometry history kept for latency compensation.
const HISTORY: Duration = Duration::from_secs(2);
/// Longest extrapolation of the last LOCAL_POSITION_NED with its velocity.
const MAX_EXTRAPOLATION: Duration = Duration::from_millis(200);
/// Longest control step integrated at once: a late poll must not kick the reference.
const MAX_TICK: Duration = Duration::from_millis(200);
/// Events kept for polling before the oldest are dropped (they are logged either way).
const MAX_QUEUED_EVENTS: usize = 4096;
/// Estimates are offered to the plausibility test only while LOCAL_POSITION_NED is this fresh:
/// three missed messages at 20 Hz. With stale odometry (a link drop) the implied wall drifts with
/// the vehicle's unseen motion, which says nothing about the sensor.
const PLAUSIBILITY_MAX_ODOMETRY_AGE: Duration = Duration::from_millis(150);
/// Smallest measurement std the wall filter will believe (m): 1 mm, the DISTANCE_SENSOR cm field's
/// resolution is coarser than this anyway.
const MIN_MEASUREMENT_STD_M: f64 = 0.001;

/// Where the controller is in its engagement life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngageState {
    /// Not started: no setpoints.
    Idle,
    /// Started, waiting for the autopilot to be armed and in GUIDED/OFFBOARD: streams holds.
    Priming,
    /// Commanding.
    Active,
    /// Stopped commanding; `start` again to re-engage.
    Disengaged(DisengageReason),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    yaw_rad: f64,
    cos: f64,
    sin: f64,
    lateral_anchor_m: f64,
    down_anchor_m: f64,
}

impl Axis {
    fn new(yaw_rad: f64, anchor_ned_m: [f64; 3]) -> Self {
        let (sin, cos) = yaw_rad.sin_cos();
        let mut axis = Axis { yaw_rad, cos, sin, lateral_anchor_m: 0.0, down_anchor_m: 0.0 };
        axis.lateral_anchor_m = axis.lateral(anchor_ned_m);
        axis.down_anchor_m = anchor_ned_m[2];
        axis
    }
    fn forward(&self, ned: [f64; 3]) -> f64 {
        ned[0] * self.cos + ned[1] * self.sin
    }
    fn lateral(&self, ned: [f64; 3]) -> f64 {
        -ned[0] * self.sin + ned[1] * self.cos
    }
    /// LOCAL_NED point at `forward_m` on the anchored line.
    fn point(&self, forward_m: f64) -> [f64; 3] {
        let l = self.lateral_anchor_m;
        [
            forward_m * self.cos - l * self.sin,
            forward_m * self.sin + l * self.cos,
            self.down_anchor_m,
        ]
    }
    /// NED vector -> body (x forward along the axis, y right, z down).
    fn body_from_ned(self, v: [f64; 3]) -> [f64; 3] {
        [self.forward(v), self.lateral(v), v[2]]
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct PositionFix {
    at: Instant,
    fix: LocalPosition,
}

/// Latest accepted range measurement, as used by the safety layer and the paper law.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AcceptedRange {
    at: Instant,
    distance_m: f64,
    /// Odometry forward coordinate the measurement belongs to (m), when known.
    forward_m: Option<f64>,
}

/// The wall-hold controller. Feed it with `handle_*`, poll setpoints at the control rate.
#[derive(Debug)]
pub struct WallHoldController {
    config: ControllerConfig,
    /// `config`'s stale limits and sensor latency, converted once.
    estimate_stale: Duration,
    position_stale: Duration,
    sensor_latency: Duration,
    state: EngageState,
    target: Option<Target>,
    position: Option<PositionFix>,
    yaw_rad: Option<f64>,
    status: Option<VehicleStatus>,
    axis: Option<Axis>,
    /// (time, forward coordinate m) of recent LOCAL_POSITION_NED fixes.
    history: VecDeque<(Instant, f64)>,
    wall: WallFilter,
    plausibility: PlausibilityMonitor,
    implausible: Option<Implausible>,
    accepted: Option<AcceptedRange>,
    reference_m: Option<f64>,
    integral_m: f64,
    last_tick: Option<Instant>,
    paper_command_m: Option<f64>,
    paper_fresh: bool,
    hold: Option<(HoldReason, f64)>,
    hold_changed: bool,
    clamped_min_distance: bool,
    clamped_step: bool,
    clamped_speed: bool,
    clamped_target: bool,
    events: VecDeque<TimedEvent>,
}

impl WallHoldController {
    /// A controller in `Idle`; fails if the configuration is invalid.
    pub fn new(config: ControllerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let wall = WallFilter::new(WallFilterParams {
            process_noise_m2_s: config.wall_process_noise_m2_s,
            gate_sigma: config.gate_sigma,
            gate_floor_m: config.gate_floor_m,
            reacquire_after: config.reacquire_after,
        });
        let plausibility = PlausibilityMonitor::new(PlausibilityParams {
            window: duration_from_secs_f64(config.plausibility_window_s),
            sigma: config.plausibility_sigma,
            floor_m: config.plausibility_floor_m,
            position_noise_m: config.position_noise_m,
            min_samples: config.plausibility_min_samples,
            warmup: duration_from_secs_f64(config.plausibility_warmup_s),
            latency_uncertainty_s: config.latency_uncertainty_s,
        });
        Ok(WallHoldController {
            plausibility,
            implausible: None,
            estimate_stale: duration_from_secs_f64(config.estimate_stale_s),
            position_stale: duration_from_secs_f64(config.position_stale_s),
            sensor_latency: duration_from_secs_f64(config.sensor_latency_s),
            config,
            state: EngageState::Idle,
            target: None,
            position: None,
            yaw_rad: None,
            status: None,
            axis: None,
            history: VecDeque::new(),
            wall,
            accepted: None,
            reference_m: None,
            integral_m: 0.0,
            last_tick: None,
            paper_command_m: None,
            paper_fresh: false,
            hold: None,
            hold_changed: false,
            clamped_min_distance: false,
            clamped_step: false,
            clamped_speed: false,
            clamped_target: false,
            events: VecDeque::new(),
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn state(&self) -> EngageState {
        self.state
    }

    /// The target wall distance from now on.
    pub fn set_target(&mut self, target: Target) {
        self.target = Some(target);
    }

    /// Starts commanding: latches the wall axis from the current heading and streams holds until
    /// the autopilot is armed and in its companion mode.
    pub fn start(&mut self, now: Instant) {
        if matches!(self.state, EngageState::Priming | EngageState::Active) {
            return;
        }
        if let (Some(p), Some(yaw)) = (self.position, self.yaw_rad) {
            self.latch_axis(yaw, p.fix.position_ned_m);
        }
        self.state = EngageState::Priming;
        self.hold = None;
        self.reference_m = None;
        self.paper_command_m = None;
        self.push(now, ControlEvent::Started);
        if let Some(status) = self.status {
            self.handle_status(now, status);
        }
    }

    /// Stops commanding.
    pub fn stop(&mut self, now: Instant) {
        if !matches!(self.state, EngageState::Disengaged(_)) {
            self.state = EngageState::Disengaged(DisengageReason::Stopped);
            self.push(now, ControlEvent::Disengaged(DisengageReason::Stopped));
        }
    }

    /// HEARTBEAT: arming and mode. Leaving the companion mode or disarming while active disengages.
    pub fn handle_status(&mut self, now: Instant, status: VehicleStatus) {
        self.status = Some(status);
        match self.state {
            EngageState::Priming if status.armed && status.companion_mode => {
                self.state = EngageState::Active;
                self.reference_m = None;
                self.last_tick = None;
                self.push(now, ControlEvent::Engaged);
            }
            EngageState::Active if !status.armed => {
                self.state = EngageState::Disengaged(DisengageReason::Disarmed);
                self.push(now, ControlEvent::Disengaged(DisengageReason::Disarmed));
            }
            EngageState::Active if !status.companion_mode => {
                self.state = EngageState::Disengaged(DisengageReason::ModeChanged);
                self.push(now, ControlEvent::Disengaged(DisengageReason::ModeChanged));
            }
            _ => {}
        }
    }

    /// LOCAL_POSITION_NED.
    pub fn handle_position(&mut self, now: Instant, fix: LocalPosition) {
        self.position = Some(PositionFix { at: now, fix });
        if self.axis.is_none() {
            if let Some(yaw) = self.yaw_rad {
                self.latch_axis(yaw, fix.position_ned_m);
            }
        }
        if let Some(axis) = self.axis {
            self.history.push_back((now, axis.forward(fix.position_ned_m)));
            while self.history.front().is_some_and(|&(t, _)| t < now - HISTORY) {
                self.history.pop_front();
            }
        }
    }

    /// ATTITUDE: heading (rad, NED yaw).
    pub fn handle_attitude(&mut self, _now: Instant, yaw_rad: f64) {
        if !yaw_rad.is_finite() {
            return;
        }
        self.yaw_rad = Some(yaw_rad);
        if self.axis.is_none() {
            if let Some(p) = self.position {
                self.latch_axis(yaw_rad, p.fix.position_ned_m);
            }
        }
    }

    /// A wall-distance estimate. Rejected when not finite, of low quality, or (tracking) an outlier.
    pub fn handle_range(&mut self, now: Instant, sample: RangeSample) {
        if !sample.distance_m.is_finite() {
            self.push(now, ControlEvent::EstimateRejected(RejectReason::NotFinite));
            return;
        }
        if sample.quality < self.config.min_quality {
            let reason = RejectReason::LowQuality { quality: sample.quality };
            self.push(now, ControlEvent::EstimateRejected(reason));
            return;
        }
        let forward_m = self.forward_at(now - self.sensor_latency);
        let tracking = self.config.law == ControlLaw::Tracking;
        if tracking && forward_m.is_none() {
            // Without odometry there is nothing to fuse with; the estimate is not used.
            return;
        }
        if let Some(forward_m) = forward_m {
            // The wall filter runs for both laws: the tracking law flies on it, and its gate keeps
            // outliers out of the plausibility window either way.
            let std_m = self.config.measurement_std_m.max(MIN_MEASUREMENT_STD_M);
            let variance_m2 = sample
                .variance_m2
                .filter(|v| v.is_finite() && *v > 0.0)
                .unwrap_or(std_m * std_m)
                .max(MIN_MEASUREMENT_STD_M * MIN_MEASUREMENT_STD_M);
            let wall_measured_m = forward_m + sample.distance_m;
            match self.wall.update(now, wall_measured_m, variance_m2) {
                WallUpdate::Rejected { innovation_m } if tracking => {
                    let reason = RejectReason::Outlier { innovation_m };
                    self.push(now, ControlEvent::EstimateRejected(reason));
                    return;
                }
                WallUpdate::Rejected { .. } => {}
                update => {
                    if update == WallUpdate::Reacquired && tracking {
                        let wall_forward_m = wall_measured_m;
                        self.push(now, ControlEvent::WallReacquired { wall_forward_m });
                        self.reference_m = None;
                    }
                    // a reacquired wall is offered too: a jump is a drift as well
                    let fresh =
                        self.position.is_some_and(|p| now - p.at <= PLAUSIBILITY_MAX_ODOMETRY_AGE);
                    if fresh {
                        self.check_plausibility(now, wall_measured_m, variance_m2);
                    }
                }
            }
        }
        self.accepted = Some(AcceptedRange { at: now, distance_m: sample.distance_m, forward_m });
        self.paper_fresh = true;
    }

    fn check_plausibility(&mut self, now: Instant, wall_measured_m: f64, variance_m2: f64) {
        if self.implausible.is_some() {
            return;
        }
        let speed_m_s = match (self.position, self.axis) {
            (Some(p), Some(axis)) => axis.forward(p.fix.velocity_ned_m_s),
            _ => 0.0,
        };
        if let Some(verdict) = self.plausibility.offer(now, wall_measured_m, variance_m2, speed_m_s)
        {
            self.implausible = Some(verdict);
            let (drift_m, bound_m) = (verdict.drift_m, verdict.bound_m);
            self.push(now, ControlEvent::SensorImplausible { drift_m, bound_m });
        }
    }

    /// Set once the wall sensor was declared implausible (latched: the controller holds from then
    /// on and never moves towards the wall again).
    pub fn implausible(&self) -> Option<Implausible> {
        self.implausible
    }

    /// Largest drift/bound ratio of the plausibility test so far (1 = trip), and when (`None`
    /// before any judged window).
    pub fn plausibility_peak(&self) -> (f64, Option<Instant>) {
        (self.plausibility.peak_ratio(), self.plausibility.peak_at())
    }

    /// The controller's current wall-distance estimate (m), for logs.
    pub fn distance_estimate_m(&self, now: Instant) -> Option<f64> {
        match self.config.law {
            ControlLaw::Paper => self.accepted.map(|a| a.distance_m),
            ControlLaw::Tracking => {
                let (wall_m, _) = self.wall.wall_m(now)?;
                Some(wall_m - self.forward_now(now)?)
            }
        }
    }

    /// Next event, oldest first.
    pub fn poll_event(&mut self) -> Option<TimedEvent> {
        self.events.pop_front()
    }

    /// The setpoint to send now, if any. Call at the control rate (10-50 Hz). The tracking law and
    /// velocity outputs produce one every call; the paper law with position output one per accepted
    /// estimate (and one per change of hold state); callers that must stream (PX4) repeat the last.
    pub fn poll_setpoint(&mut self, now: Instant) -> Option<Setpoint> {
        if !matches!(self.state, EngageState::Priming | EngageState::Active) {
            return None;
        }
        let fix = self.position?;
        if self.axis.is_none() {
            let yaw = self.yaw_rad?;
            self.latch_axis(yaw, fix.fix.position_ned_m);
        }
        let axis = self.axis?;
        let forward_now = self.forward_now(now)?;
        let dt_s = self.last_tick.map_or(0.0, |t| (now - t).min(MAX_TICK).as_secs_f64());
        self.last_tick = Some(now);

        let hold_reason = if self.state == EngageState::Priming {
            Some(HoldReason::Priming)
        } else if self.implausible.is_some() {
            Some(HoldReason::SensorImplausible)
        } else if now - fix.at > self.position_stale {
            Some(HoldReason::PositionStale)
        } else {
            match self.accepted {
                None => Some(HoldReason::NoEstimate),
                Some(a) if now - a.at > self.estimate_stale => Some(HoldReason::EstimateStale),
                Some(_)
                    if self.config.law == ControlLaw::Tracking
                        && self.wall.wall_m(now).is_none() =>
                {
                    Some(HoldReason::NoEstimate)
                }
                Some(_) => None,
            }
        };
        if let Some(reason) = hold_reason {
            return Some(self.hold_setpoint(now, axis, reason, forward_now));
        }
        if let Some((_, _)) = self.hold.take() {
            self.push(now, ControlEvent::HoldExited);
            self.hold_changed = true;
            self.reference_m = None;
            self.paper_command_m = None;
        }
        match self.config.law {
            ControlLaw::Tracking => {
                let (command_m, feedforward_m_s) = self.tracking_command(now, dt_s, forward_now)?;
                Some(self.finish(now, axis, command_m, forward_now, feedforward_m_s, None))
            }
            ControlLaw::Paper => {
                if self.paper_fresh {
                    self.paper_fresh = false;
                    let a = self.accepted?;
                    let target_m = self.clamped_target(now).distance_m;
                    // x_c = Kp (x_t - x_p): a correction of the wall distance; + = away from the wall.
                    let correction_m = self.config.paper_kp * (target_m - a.distance_m);
                    let base_m = a.forward_m.unwrap_or(forward_now);
                    self.paper_command_m = Some(base_m - correction_m);
                } else if self.config.output == OutputKind::Position && !self.hold_changed {
                    return None;
                }
                let command_m = self.paper_command_m.unwrap_or(forward_now);
                Some(self.finish(now, axis, command_m, forward_now, 0.0, None))
            }
        }
    }

    /// Tracking law: returns the commanded forward coordinate and the reference's velocity.
    fn tracking_command(
        &mut self,
        now: Instant,
        dt_s: f64,
        forward_now: f64,
    ) -> Option<(f64, f64)> {
        let target = self.clamped_target(now);
        let (wall_m, _) = self.wall.wall_m(now)?;
        let desired_m = wall_m - target.distance_m;
        // Target distance growing = moving away from the wall = forward coordinate shrinking.
        let feedforward_m_s = -target.rate_m_s;
        let v_max = self.config.max_speed_m_s;
        let reference_m = *self.reference_m.get_or_insert(forward_now);
        let reference_rate = (feedforward_m_s
            + self.config.reference_gain_per_s * (desired_m - reference_m))
            .clamp(-v_max, v_max);
        let reference_m = reference_m + reference_rate * dt_s;
        self.reference_m = Some(reference_m);
        let error_m = reference_m - forward_now;
        if error_m.abs() < self.config.integral_band_m {
            let limit = self.config.integral_limit_m;
            self.integral_m = (self.integral_m + self.config.integral_gain_per_s * error_m * dt_s)
                .clamp(-limit, limit);
        }
        Some((reference_m + self.integral_m, reference_rate))
    }

    fn hold_setpoint(
        &mut self,
        now: Instant,
        axis: Axis,
        reason: HoldReason,
        forward_now: f64,
    ) -> Setpoint {
        let hold_point_m = match self.hold {
            Some((old, point)) => {
                if old != reason {
                    self.push(now, ControlEvent::HoldEntered(reason));
                    self.hold = Some((reason, point));
                }
                point
            }
            None => {
                self.push(now, ControlEvent::HoldEntered(reason));
                self.hold = Some((reason, forward_now));
                self.hold_changed = true;
                forward_now
            }
        };
        self.reference_m = None;
        // A hold never moves towards the wall: hold where we are or back off.
        let point_m = hold_point_m.min(forward_now);
        self.finish(now, axis, point_m, forward_now, 0.0, Some(reason))
    }

    fn clamped_target(&mut self, now: Instant) -> Target {
        let target = self.target.or_else(|| self.accepted.map(|a| Target::hold_at(a.distance_m)));
        let target = target.unwrap_or(Target::hold_at(self.config.min_distance_m));
        let limit_m = self.config.min_distance_m;
        if target.distance_m < limit_m || !target.distance_m.is_finite() {
            if !self.clamped_target {
                self.clamped_target = true;
                let requested_m = target.distance_m;
                self.push(now, ControlEvent::TargetClamped { requested_m, limit_m });
            }
            return Target::hold_at(limit_m);
        }
        self.clamped_target = false;
        Target {
            rate_m_s: if target.rate_m_s.is_finite() { target.rate_m_s } else { 0.0 },
            ..target
        }
    }

    /// The wall coordinate the safety layer trusts: the nearer of the gated wall filter and the
    /// last accepted raw measurement, for both laws (the paper law flies on raw estimates, but a
    /// confident outlier must not move its minimum-distance limit beyond the gated wall).
    fn safe_wall_m(&self, now: Instant) -> Option<f64> {
        let raw = self.raw_wall_m();
        match (raw, self.wall.wall_m(now).map(|(w, _)| w)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The last accepted raw measurement as a wall coordinate.
    fn raw_wall_m(&self) -> Option<f64> {
        self.accepted.and_then(|a| a.forward_m.map(|f| f + a.distance_m))
    }

    /// The wall the setpoint's commanded distance is reported against: the one the law flies on
    /// (tracking: the nearer of filter and raw; paper: the raw estimate).
    fn reported_wall_m(&self, now: Instant) -> Option<f64> {
        match self.config.law {
            ControlLaw::Tracking => self.safe_wall_m(now),
            ControlLaw::Paper => self.raw_wall_m(),
        }
    }

    /// The safety layer: minimum wall distance, step and speed limits; then the output conversion.
    fn finish(
        &mut self,
        now: Instant,
        axis: Axis,
        command_m: f64,
        forward_now: f64,
        mut feedforward_m_s: f64,
        hold: Option<HoldReason>,
    ) -> Setpoint {
        self.hold_changed = false;
        let mut command_m = command_m;
        let wall_m = self.safe_wall_m(now);
        if let Some(wall_m) = wall_m {
            let limit_m = wall_m - self.config.min_distance_m;
            if command_m > limit_m {
                if !self.clamped_min_distance {
                    self.clamped_min_distance = true;
                    let requested_distance_m = wall_m - command_m;
                    let limit_m = self.config.min_distance_m;
                    self.push(
                        now,
                        ControlEvent::MinDistanceClamped { requested_distance_m, limit_m },
                    );
                }
                command_m = limit_m;
                feedforward_m_s = feedforward_m_s.min(0.0);
            } else {
                self.clamped_min_distance = false;
            }
        }
        let step_m = command_m - forward_now;
        let max_step_m = self.config.max_step_m;
        if step_m.abs() > max_step_m {
            if !self.clamped_step {
                self.clamped_step = true;
                self.push(
                    now,
                    ControlEvent::StepLimited { requested_m: step_m, limit_m: max_step_m },
                );
            }
            command_m = forward_now + max_step_m.copysign(step_m);
        } else {
            self.clamped_step = false;
        }
        let commanded_distance_m = self.reported_wall_m(now).map(|w| w - command_m);
        let kind = match self.config.output {
            OutputKind::Position => {
                let target_ned_m = axis.point(command_m);
                let now_ned = self.position_ned_now(now);
                let delta = [
                    target_ned_m[0] - now_ned[0],
                    target_ned_m[1] - now_ned[1],
                    target_ned_m[2] - now_ned[2],
                ];
                SetpointKind::Position { body_offset_m: axis.body_from_ned(delta), target_ned_m }
            }
            OutputKind::Velocity => {
                let requested =
                    self.config.velocity_gain_per_s * (command_m - forward_now) + feedforward_m_s;
                let limit = self.config.max_speed_m_s;
                let forward_m_s = if requested.abs() > limit {
                    if !self.clamped_speed {
                        self.clamped_speed = true;
                        self.push(
                            now,
                            ControlEvent::SpeedLimited {
                                requested_m_s: requested,
                                limit_m_s: limit,
                            },
                        );
                    }
                    limit.copysign(requested)
                } else {
                    self.clamped_speed = false;
                    requested
                };
                let velocity_ned_m_s = [forward_m_s * axis.cos, forward_m_s * axis.sin, 0.0];
                SetpointKind::Velocity { forward_m_s, velocity_ned_m_s }
            }
        };
        Setpoint { kind, yaw_rad: axis.yaw_rad, commanded_distance_m, hold }
    }

    fn latch_axis(&mut self, yaw_rad: f64, anchor_ned_m: [f64; 3]) {
        let axis = Axis::new(yaw_rad, anchor_ned_m);
        let changed = self.axis.is_none_or(|old| (old.yaw_rad - yaw_rad).abs() > 1e-3);
        if changed {
            // A new axis invalidates the wall coordinate and the odometry history.
            self.wall.reset();
            self.plausibility.reset();
            self.history.clear();
            self.accepted = None;
        }
        self.axis = Some(axis);
    }

    fn position_ned_now(&self, now: Instant) -> [f64; 3] {
        let Some(p) = self.position else { return [0.0; 3] };
        let dt_s = (now - p.at).min(MAX_EXTRAPOLATION).as_secs_f64();
        let mut ned = p.fix.position_ned_m;
        for (x, v) in ned.iter_mut().zip(p.fix.velocity_ned_m_s) {
            *x += v * dt_s;
        }
        ned
    }

    fn forward_now(&self, now: Instant) -> Option<f64> {
        self.position?;
        Some(self.axis?.forward(self.position_ned_now(now)))
    }

    /// Odometry forward coordinate at `at`, interpolated from the history.
    fn forward_at(&self, at: Instant) -> Option<f64> {
        let mut prev: Option<(Instant, f64)> = None;
        for &(t, f) in &self.history {
            if t >= at {
                return Some(match prev {
                    Some((t0, f0)) if t > t0 => {
                        f0 + (f - f0) * (at - t0).as_secs_f64() / (t - t0).as_secs_f64()
                    }
                    _ => f,
                });
            }
            prev = Some((t, f));
        }
        prev.map(|(_, f)| f)
    }

    fn push(&mut self, at: Instant, event: ControlEvent) {
        let timed = TimedEvent { at, event };
        timed.log();
        if self.events.len() >= MAX_QUEUED_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(timed);
    }
}
