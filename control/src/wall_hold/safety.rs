//! The safety layer every setpoint passes through: when to hold (and where), the target clamp,
//! and the minimum-distance, step and speed limits, each raising its event once per episode.
//!
//! A hold is never only a position in the odometry's frame: a frame that jumps or wanders (a
//! GPS-based EKF) moves a held point with it, into the wall. Where the range is fresh a hold also
//! keeps the range it began at (never less than the minimum distance) against the wall the newest
//! readings put in the current frame, and the nearer-to-safety of the two wins: the vehicle backs
//! off when the range says it closed in, and never moves towards the wall on the range's word.

use propsonar_time::{duration_from_secs_f64, Duration, Instant};

use crate::config::ControllerConfig;
use crate::events::{ControlEvent, EventQueue, HoldReason};
use crate::inputs::Target;

/// What the hold decision looks at, in the order it is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HoldInputs {
    /// Started but not yet handed over.
    pub(crate) priming: bool,
    /// The sensor was declared implausible.
    pub(crate) implausible: bool,
    /// Age of the last LOCAL_POSITION_NED.
    pub(crate) position_age: Duration,
    /// Age of the last accepted estimate, if any.
    pub(crate) estimate_age: Option<Duration>,
    /// The law has a wall to fly on (the tracking law needs the filter's).
    pub(crate) wall_known: bool,
}

/// A hold in force: why, the forward coordinate it holds, and the wall distance it keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hold {
    reason: HoldReason,
    point_m: f64,
    /// The range the hold keeps (m): the range when it began (or when the first fresh one came),
    /// never below the minimum distance.
    distance_m: Option<f64>,
}

/// Limits, the current hold, and which clamps are active (their events fire on entry only).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SafetyLayer {
    min_distance_m: f64,
    max_step_m: f64,
    max_speed_m_s: f64,
    estimate_stale: Duration,
    position_stale: Duration,
    /// The hold in force.
    hold: Option<Hold>,
    /// A hold began or ended since the last setpoint (the paper law sends one then).
    hold_changed: bool,
    clamped_min_distance: bool,
    clamped_step: bool,
    clamped_speed: bool,
    clamped_target: bool,
}

impl SafetyLayer {
    pub(crate) fn new(config: &ControllerConfig) -> Self {
        SafetyLayer {
            min_distance_m: config.min_distance_m,
            max_step_m: config.max_step_m,
            max_speed_m_s: config.max_speed_m_s,
            estimate_stale: duration_from_secs_f64(config.estimate_stale_s),
            position_stale: duration_from_secs_f64(config.position_stale_s),
            hold: None,
            hold_changed: false,
            clamped_min_distance: false,
            clamped_step: false,
            clamped_speed: false,
            clamped_target: false,
        }
    }

    /// Why the controller must hold now, if it must.
    pub(crate) fn hold_reason(&self, inputs: HoldInputs) -> Option<HoldReason> {
        if inputs.priming {
            Some(HoldReason::Priming)
        } else if inputs.implausible {
            Some(HoldReason::SensorImplausible)
        } else if inputs.position_age > self.position_stale {
            Some(HoldReason::PositionStale)
        } else {
            match inputs.estimate_age {
                None => Some(HoldReason::NoEstimate),
                Some(age) if age > self.estimate_stale => Some(HoldReason::EstimateStale),
                Some(_) if !inputs.wall_known => Some(HoldReason::NoEstimate),
                Some(_) => None,
            }
        }
    }

    /// Holds for `reason`: the point held is where the vehicle was when the hold began (a change
    /// of reason keeps it), never nearer the wall than the vehicle is now, and, where the newest
    /// readings put the wall at `range_wall_m` in the current frame, never nearer than the range
    /// the hold keeps (see the module comment).
    pub(crate) fn hold_point_m(
        &mut self,
        now: Instant,
        reason: HoldReason,
        forward_now_m: f64,
        range_wall_m: Option<f64>,
        events: &mut EventQueue,
    ) -> f64 {
        let hold = match self.hold.as_mut() {
            Some(hold) => {
                if hold.reason != reason {
                    events.push(now, ControlEvent::HoldEntered(reason));
                    hold.reason = reason;
                }
                hold
            }
            None => {
                events.push(now, ControlEvent::HoldEntered(reason));
                self.hold_changed = true;
                self.hold.insert(Hold { reason, point_m: forward_now_m, distance_m: None })
            }
        };
        let mut point_m = hold.point_m.min(forward_now_m);
        if let Some(wall_m) = range_wall_m {
            let min_m = self.min_distance_m;
            let keep_m = *hold.distance_m.get_or_insert((wall_m - forward_now_m).max(min_m));
            point_m = point_m.min(wall_m - keep_m);
        }
        point_m
    }

    /// Ends a hold in force; `true` when one ended (the laws restart from the vehicle).
    pub(crate) fn exit_hold(&mut self, now: Instant, events: &mut EventQueue) -> bool {
        if self.hold.take().is_none() {
            return false;
        }
        events.push(now, ControlEvent::HoldExited);
        self.hold_changed = true;
        true
    }

    /// Forgets the hold (a start) without an event.
    pub(crate) fn forget_hold(&mut self) {
        self.hold = None;
    }

    pub(crate) fn hold_changed(&self) -> bool {
        self.hold_changed
    }

    /// The mission's target, never below the minimum distance, with a finite rate.
    pub(crate) fn clamp_target(
        &mut self,
        now: Instant,
        target: Target,
        events: &mut EventQueue,
    ) -> Target {
        let limit_m = self.min_distance_m;
        if target.distance_m < limit_m || !target.distance_m.is_finite() {
            if !self.clamped_target {
                self.clamped_target = true;
                let requested_m = target.distance_m;
                events.push(now, ControlEvent::TargetClamped { requested_m, limit_m });
            }
            return Target::hold_at(limit_m);
        }
        self.clamped_target = false;
        Target {
            rate_m_s: if target.rate_m_s.is_finite() { target.rate_m_s } else { 0.0 },
            ..target
        }
    }

    /// The minimum wall distance (against `safe_wall_m`, the nearest wall believed) and the step
    /// limit from the vehicle's forward coordinate. Every setpoint passes here. Returns the command
    /// (m) and the feed-forward (m/s), cut to "not towards the wall" when the minimum distance
    /// clamped.
    pub(crate) fn limit_position(
        &mut self,
        now: Instant,
        command_m: f64,
        forward_now_m: f64,
        feedforward_m_s: f64,
        safe_wall_m: Option<f64>,
        events: &mut EventQueue,
    ) -> (f64, f64) {
        self.hold_changed = false;
        let (mut command_m, mut feedforward_m_s) = (command_m, feedforward_m_s);
        if let Some(wall_m) = safe_wall_m {
            let limit_m = wall_m - self.min_distance_m;
            if command_m > limit_m {
                if !self.clamped_min_distance {
                    self.clamped_min_distance = true;
                    let requested_distance_m = wall_m - command_m;
                    let limit_m = self.min_distance_m;
                    events.push(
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
        let step_m = command_m - forward_now_m;
        let max_step_m = self.max_step_m;
        if step_m.abs() > max_step_m {
            if !self.clamped_step {
                self.clamped_step = true;
                events.push(
                    now,
                    ControlEvent::StepLimited { requested_m: step_m, limit_m: max_step_m },
                );
            }
            command_m = forward_now_m + max_step_m.copysign(step_m);
        } else {
            self.clamped_step = false;
        }
        (command_m, feedforward_m_s)
    }

    /// The speed limit on a velocity command (m/s).
    pub(crate) fn limit_speed(
        &mut self,
        now: Instant,
        requested_m_s: f64,
        events: &mut EventQueue,
    ) -> f64 {
        let limit_m_s = self.max_speed_m_s;
        if requested_m_s.abs() > limit_m_s {
            if !self.clamped_speed {
                self.clamped_speed = true;
                events.push(now, ControlEvent::SpeedLimited { requested_m_s, limit_m_s });
            }
            limit_m_s.copysign(requested_m_s)
        } else {
            self.clamped_speed = false;
            requested_m_s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FRESH: HoldInputs = HoldInputs {
        priming: false,
        implausible: false,
        position_age: Duration::ZERO,
        estimate_age: Some(Duration::ZERO),
        wall_known: true,
    };

    fn drain(events: &mut EventQueue) -> Vec<ControlEvent> {
        std::iter::from_fn(|| events.pop()).map(|e| e.event).collect()
    }

    #[test]
    fn hold_reasons_in_order_of_precedence() {
        let s = SafetyLayer::new(&ControllerConfig::default());
        let stale = Duration::from_millis(600);
        assert_eq!(s.hold_reason(FRESH), None);
        let all_bad = HoldInputs {
            priming: true,
            implausible: true,
            position_age: stale,
            estimate_age: None,
            wall_known: false,
        };
        assert_eq!(s.hold_reason(all_bad), Some(HoldReason::Priming));
        let h = HoldInputs { priming: false, ..all_bad };
        assert_eq!(s.hold_reason(h), Some(HoldReason::SensorImplausible));
        let h = HoldInputs { implausible: false, ..h };
        assert_eq!(s.hold_reason(h), Some(HoldReason::PositionStale));
        let h = HoldInputs { position_age: Duration::ZERO, ..h };
        assert_eq!(s.hold_reason(h), Some(HoldReason::NoEstimate));
        let h = HoldInputs { estimate_age: Some(stale), ..h };
        assert_eq!(s.hold_reason(h), Some(HoldReason::EstimateStale));
        let h = HoldInputs { estimate_age: Some(Duration::ZERO), ..h };
        assert_eq!(s.hold_reason(h), Some(HoldReason::NoEstimate), "no wall to fly on");
    }

    #[test]
    fn a_hold_keeps_its_point_backs_off_only_and_ends_once() {
        let mut s = SafetyLayer::new(&ControllerConfig::default());
        let mut events = EventQueue::default();
        let now = Instant::ZERO;
        assert_eq!(s.hold_point_m(now, HoldReason::NoEstimate, 1.0, None, &mut events), 1.0);
        assert!(s.hold_changed());
        assert_eq!(s.hold_point_m(now, HoldReason::EstimateStale, 1.2, None, &mut events), 1.0);
        assert_eq!(s.hold_point_m(now, HoldReason::EstimateStale, 0.9, None, &mut events), 0.9);
        assert!(s.exit_hold(now, &mut events));
        assert!(!s.exit_hold(now, &mut events));
        assert_eq!(
            drain(&mut events),
            [
                ControlEvent::HoldEntered(HoldReason::NoEstimate),
                ControlEvent::HoldEntered(HoldReason::EstimateStale),
                ControlEvent::HoldExited,
            ]
        );
    }

    #[test]
    fn a_hold_keeps_its_range_when_the_frame_moves_and_never_closes_in_on_the_range_s_word() {
        let config = ControllerConfig::default();
        let min_m = config.min_distance_m;
        let mut s = SafetyLayer::new(&config);
        let mut events = EventQueue::default();
        let now = Instant::ZERO;
        let implausible = HoldReason::SensorImplausible;
        // the hold begins at forward 1.0 with the wall 0.2 m ahead: it keeps 0.2 m
        assert_eq!(s.hold_point_m(now, implausible, 1.0, Some(1.2), &mut events), 1.0);
        // the frame jumps 0.3 m: the wall now reads 0.9, the held 1.0 is beyond it, and the
        // vehicle, truly 5 cm nearer, reads 0.75: the hold backs off to 0.2 m from the wall the
        // range shows, 5 cm behind the vehicle
        let p = s.hold_point_m(now, implausible, 0.75, Some(0.9), &mut events);
        assert!((p - 0.7).abs() < 1e-12, "{p}");
        // the range says the wall is farther (a forger, or the frame moving the other way): the
        // held point does not move towards it
        assert_eq!(s.hold_point_m(now, implausible, 1.0, Some(2.0), &mut events), 1.0);
        // without a fresh range it holds the point as before
        assert_eq!(s.hold_point_m(now, implausible, 1.0, None, &mut events), 1.0);
        // a hold that begins inside the minimum distance backs off to it
        let mut s = SafetyLayer::new(&config);
        let p = s.hold_point_m(now, implausible, 1.0, Some(1.05), &mut events);
        assert!((p - (1.05 - min_m)).abs() < 1e-12, "{p}");
        // a hold begun with no range keeps the first fresh range it gets
        let mut s = SafetyLayer::new(&config);
        assert_eq!(s.hold_point_m(now, HoldReason::NoEstimate, 1.0, None, &mut events), 1.0);
        assert_eq!(s.hold_point_m(now, HoldReason::NoEstimate, 1.0, Some(1.3), &mut events), 1.0);
        let p = s.hold_point_m(now, HoldReason::NoEstimate, 1.0, Some(1.2), &mut events);
        assert!((p - 0.9).abs() < 1e-12, "{p}");
    }

    #[test]
    fn clamps_raise_their_event_once_per_episode() {
        let config = ControllerConfig::default();
        let (min_m, step_m, v_max) =
            (config.min_distance_m, config.max_step_m, config.max_speed_m_s);
        let mut s = SafetyLayer::new(&config);
        let mut events = EventQueue::default();
        let now = Instant::ZERO;
        let t = s.clamp_target(now, Target { distance_m: 0.01, rate_m_s: 1.0 }, &mut events);
        assert_eq!(t, Target::hold_at(min_m));
        s.clamp_target(now, Target::hold_at(f64::NAN), &mut events);
        let t = s.clamp_target(now, Target { distance_m: 0.3, rate_m_s: f64::NAN }, &mut events);
        assert_eq!(t, Target::hold_at(0.3));
        // wall at 1.0: a command to 0.99 is moved back to 1.0 - min, feed-forward cut
        let (command_m, feedforward_m_s) =
            s.limit_position(now, 0.99, 0.9, 0.05, Some(1.0), &mut events);
        assert!((command_m - (1.0 - min_m)).abs() < 1e-12 && feedforward_m_s == 0.0);
        s.limit_position(now, 0.99, 0.9, 0.05, Some(1.0), &mut events);
        let l = s.limit_position(now, -1.0, 0.0, -0.05, None, &mut events);
        assert_eq!(l, (-step_m, -0.05));
        assert_eq!(s.limit_speed(now, -1.0, &mut events), -v_max);
        assert_eq!(s.limit_speed(now, -1.0, &mut events), -v_max);
        assert_eq!(s.limit_speed(now, 0.01, &mut events), 0.01);
        let kinds: Vec<_> = drain(&mut events)
            .into_iter()
            .map(|e| format!("{e:?}").split([' ', '{', '(']).next().unwrap_or_default().to_string())
            .collect();
        assert_eq!(kinds, ["TargetClamped", "MinDistanceClamped", "StepLimited", "SpeedLimited"]);
    }
}
