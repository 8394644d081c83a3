//! Events the controller reports (engagement, holds, rejected estimates, safety clamps); each is
//! logged through `tracing` when raised and kept for the caller to poll.

use propsonar_time::Instant;

/// Why the controller is holding instead of following the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldReason {
    /// No accepted estimate yet.
    NoEstimate,
    /// The last accepted estimate is older than the stale limit.
    EstimateStale,
    /// LOCAL_POSITION_NED is older than the stale limit.
    PositionStale,
    /// Before the autopilot hands control over (PX4 wants setpoints before OFFBOARD).
    Priming,
    /// The wall sensor drifted against the vehicle's own motion: held for the rest of the run.
    SensorImplausible,
}

/// Why an estimate was not used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RejectReason {
    LowQuality { quality: u8 },
    Outlier { innovation_m: f64 },
    NotFinite,
}

/// Why the controller stopped commanding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisengageReason {
    /// The autopilot left GUIDED/OFFBOARD (pilot or failsafe).
    ModeChanged,
    /// The vehicle disarmed.
    Disarmed,
    /// The caller stopped the controller.
    Stopped,
}

/// Something the controller did on its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlEvent {
    Started,
    Engaged,
    Disengaged(DisengageReason),
    HoldEntered(HoldReason),
    HoldExited,
    EstimateRejected(RejectReason),
    /// The wall filter threw its state away after consistent disagreement.
    WallReacquired {
        wall_forward_m: f64,
    },
    /// A setpoint was moved back to keep the commanded distance at the minimum.
    MinDistanceClamped {
        requested_distance_m: f64,
        limit_m: f64,
    },
    /// A setpoint step was shortened to the step limit.
    StepLimited {
        requested_m: f64,
        limit_m: f64,
    },
    /// A commanded speed was cut to the speed limit.
    SpeedLimited {
        requested_m_s: f64,
        limit_m_s: f64,
    },
    /// The mission's target was below the minimum distance.
    TargetClamped {
        requested_m: f64,
        limit_m: f64,
    },
    /// The implied wall drifted beyond the plausibility bound over the window: the sensor is not
    /// believed any more and the controller holds.
    SensorImplausible {
        drift_m: f64,
        bound_m: f64,
    },
}

/// An event with the time it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedEvent {
    pub at: Instant,
    pub event: ControlEvent,
}

impl TimedEvent {
    /// Logs the event: safety-relevant ones at warn, routine ones at info, per-estimate ones at debug.
    pub fn log(&self) {
        let t = self.at.as_secs_f64();
        match self.event {
            ControlEvent::Started | ControlEvent::Engaged | ControlEvent::HoldExited => {
                tracing::info!(t_s = t, event = ?self.event, "wall-hold");
            }
            ControlEvent::EstimateRejected(_) => {
                tracing::debug!(t_s = t, event = ?self.event, "wall-hold");
            }
            _ => tracing::warn!(t_s = t, event = ?self.event, "wall-hold"),
        }
    }
}

/// Events kept for polling before the oldest are dropped (they are logged either way).
const MAX_QUEUED_EVENTS: usize = 4096;

/// The controller's event queue: every part of the controller pushes into it, the caller polls.
#[derive(Debug, Default)]
pub(crate) struct EventQueue {
    events: std::collections::VecDeque<TimedEvent>,
}

impl EventQueue {
    /// Logs `event` and queues it, dropping the oldest when full.
    pub(crate) fn push(&mut self, at: Instant, event: ControlEvent) {
        let timed = TimedEvent { at, event };
        timed.log();
        if self.events.len() >= MAX_QUEUED_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(timed);
    }

    /// The oldest queued event.
    pub(crate) fn pop(&mut self) -> Option<TimedEvent> {
        self.events.pop_front()
    }
}
