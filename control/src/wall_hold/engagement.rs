//! The engagement life cycle (Idle, Priming, Active, Disengaged) and the events of its
//! transitions. Knows nothing of laws or limits: the controller resets those on a transition.

use propsonar_time::Instant;

use crate::events::{ControlEvent, DisengageReason, EventQueue};
use crate::inputs::VehicleStatus;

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

/// A transition the rest of the controller must react to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Transition {
    /// Priming -> Active: the laws start from the vehicle's position.
    Engaged,
    /// Active -> Disengaged.
    Disengaged(DisengageReason),
}

/// The engagement state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Engagement {
    state: EngageState,
}

impl Engagement {
    pub(crate) fn new() -> Self {
        Engagement { state: EngageState::Idle }
    }

    pub(crate) fn state(&self) -> EngageState {
        self.state
    }

    /// Priming or Active: setpoints are produced.
    pub(crate) fn is_commanding(&self) -> bool {
        matches!(self.state, EngageState::Priming | EngageState::Active)
    }

    /// Starts priming; `false` (and nothing happens) when already priming or active.
    pub(crate) fn start(&mut self, now: Instant, events: &mut EventQueue) -> bool {
        if self.is_commanding() {
            return false;
        }
        self.state = EngageState::Priming;
        events.push(now, ControlEvent::Started);
        true
    }

    /// Stops commanding (a no-op once disengaged).
    pub(crate) fn stop(&mut self, now: Instant, events: &mut EventQueue) {
        if !matches!(self.state, EngageState::Disengaged(_)) {
            self.disengage(now, DisengageReason::Stopped, events);
        }
    }

    /// HEARTBEAT: priming engages once armed in the companion mode; disarming or leaving that mode
    /// while active disengages.
    pub(crate) fn handle_status(
        &mut self,
        now: Instant,
        status: VehicleStatus,
        events: &mut EventQueue,
    ) -> Option<Transition> {
        let reason = match self.state {
            EngageState::Priming if status.armed && status.companion_mode => {
                self.state = EngageState::Active;
                events.push(now, ControlEvent::Engaged);
                return Some(Transition::Engaged);
            }
            EngageState::Active if !status.armed => DisengageReason::Disarmed,
            EngageState::Active if !status.companion_mode => DisengageReason::ModeChanged,
            _ => return None,
        };
        self.disengage(now, reason, events);
        Some(Transition::Disengaged(reason))
    }

    fn disengage(&mut self, now: Instant, reason: DisengageReason, events: &mut EventQueue) {
        self.state = EngageState::Disengaged(reason);
        events.push(now, ControlEvent::Disengaged(reason));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARMED_GUIDED: VehicleStatus = VehicleStatus { armed: true, companion_mode: true };

    fn drain(events: &mut EventQueue) -> Vec<ControlEvent> {
        std::iter::from_fn(|| events.pop()).map(|e| e.event).collect()
    }

    #[test]
    fn primes_engages_disengages_and_restarts() {
        let mut events = EventQueue::default();
        let mut e = Engagement::new();
        let t = Instant::from_millis;
        assert_eq!(e.handle_status(t(0), ARMED_GUIDED, &mut events), None, "idle ignores status");
        assert!(e.start(t(10), &mut events));
        assert!(!e.start(t(20), &mut events), "a second start is a no-op");
        assert_eq!(e.state(), EngageState::Priming);
        let manual = VehicleStatus { armed: true, companion_mode: false };
        assert_eq!(e.handle_status(t(30), manual, &mut events), None);
        assert_eq!(e.handle_status(t(40), ARMED_GUIDED, &mut events), Some(Transition::Engaged));
        assert_eq!(e.handle_status(t(50), ARMED_GUIDED, &mut events), None);
        let left = e.handle_status(t(60), manual, &mut events);
        assert_eq!(left, Some(Transition::Disengaged(DisengageReason::ModeChanged)));
        assert!(!e.is_commanding());
        e.stop(t(70), &mut events);
        assert_eq!(e.state(), EngageState::Disengaged(DisengageReason::ModeChanged));
        assert!(e.start(t(80), &mut events));
        assert_eq!(e.handle_status(t(90), ARMED_GUIDED, &mut events), Some(Transition::Engaged));
        let disarmed = VehicleStatus { armed: false, companion_mode: true };
        let off = e.handle_status(t(100), disarmed, &mut events);
        assert_eq!(off, Some(Transition::Disengaged(DisengageReason::Disarmed)));
        assert_eq!(
            drain(&mut events),
            [
                ControlEvent::Started,
                ControlEvent::Engaged,
                ControlEvent::Disengaged(DisengageReason::ModeChanged),
                ControlEvent::Started,
                ControlEvent::Engaged,
                ControlEvent::Disengaged(DisengageReason::Disarmed),
            ]
        );
    }

    #[test]
    fn stop_disengages_from_any_state_but_once() {
        let mut events = EventQueue::default();
        let mut e = Engagement::new();
        e.stop(Instant::ZERO, &mut events);
        e.stop(Instant::ZERO, &mut events);
        assert_eq!(e.state(), EngageState::Disengaged(DisengageReason::Stopped));
        assert_eq!(drain(&mut events), [ControlEvent::Disengaged(DisengageReason::Stopped)]);
    }
}
