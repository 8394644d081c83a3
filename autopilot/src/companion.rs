//! The companion's whole wall-hold job, sans-IO: the autopilot session (MAVLink edge) and the
//! mission runner (controller + log) wired together. Frames in, frames out, ticks from the caller.

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;

use propsonar_dialect::propsonar::MavSeverity;

use crate::session::{
    AutopilotSession, Handshake, Observation, RangeSource, ReleaseStatus, SessionConfig,
};
use propsonar_control::{ConfigError, ControllerConfig};

use propsonar_control::mission::runner::{MissionRunner, RunnerState};
use propsonar_control::mission::segments::Mission;
use propsonar_router::node::{Duration, Instant, Node, Periodic, Sender};

/// The control tick period (20 Hz, above PX4's 10 Hz setpoint streaming need): the companion's
/// own timer ([`Node::poll_timeout`]).
pub const CONTROL_PERIOD: Duration = Duration::from_millis(50);

/// Which DISTANCE_SENSOR feeds the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Feedback {
    /// The acoustic sensor (type ULTRASOUND or anything not a laser).
    Acoustic,
    /// The optical rangefinder (type LASER), the paper's baseline.
    Rangefinder,
}

/// Session + runner.
#[derive(Debug)]
pub struct CompanionCore {
    session: AutopilotSession,
    runner: MissionRunner,
    feedback: Feedback,
    have_position: bool,
    have_yaw: bool,
    started: bool,
    released: bool,
    implausible_reported: bool,
    ticks: Periodic,
    /// A first control tick off the [`CONTROL_PERIOD`] grid (see [`CompanionCore::first_tick_at`]).
    first_tick: Option<Instant>,
}

impl CompanionCore {
    pub fn new(
        mission: Mission,
        controller: ControllerConfig,
        session: SessionConfig,
        feedback: Feedback,
    ) -> Result<Self, ConfigError> {
        Ok(CompanionCore {
            session: AutopilotSession::new(session),
            runner: MissionRunner::new(mission, controller)?,
            feedback,
            have_position: false,
            have_yaw: false,
            started: false,
            released: false,
            implausible_reported: false,
            ticks: Periodic::new(Instant::ZERO, CONTROL_PERIOD),
            first_tick: None,
        })
    }

    pub fn runner(&self) -> &MissionRunner {
        &self.runner
    }

    pub fn runner_mut(&mut self) -> &mut MissionRunner {
        &mut self.runner
    }

    pub fn session(&self) -> &AutopilotSession {
        &self.session
    }

    /// True once the mission finished or aborted and the hand-back was sent (or not needed: the
    /// pilot took over or the vehicle disarmed).
    pub fn done(&self) -> bool {
        self.released
    }

    /// True once [`Self::done`] and the hand-back is no longer pending (confirmed or failed).
    pub fn release_settled(&self) -> bool {
        self.released && !matches!(self.session.release_status(), ReleaseStatus::Pending { .. })
    }

    /// Ends the mission now (a signal, a fatal error): stops the controller and streaming and
    /// hands the vehicle back to a hold mode. [`Self::tick`] must keep being called until
    /// [`Self::release_settled`] so the mode command is resent and confirmed.
    pub fn release(&mut self, now: Instant) {
        if self.released {
            return;
        }
        self.released = true;
        self.runner.controller_mut().stop(now);
        self.session.release(now);
    }

    /// A frame from the link.
    pub fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        let Some(obs) = self.session.handle_message(now, header, message) else { return };
        match obs {
            Observation::Status(s) => self.runner.handle_status(now, s),
            Observation::Position(p) => {
                self.have_position = true;
                self.runner.handle_position(now, p);
            }
            Observation::Yaw(y) => {
                self.have_yaw = true;
                self.runner.handle_attitude(now, y);
            }
            Observation::Range { sample, source } => {
                if source == RangeSource::Rangefinder && sample.quality > 1 {
                    self.runner.handle_rangefinder(now, sample.distance_m);
                }
                let wanted = match self.feedback {
                    Feedback::Rangefinder => source == RangeSource::Rangefinder,
                    Feedback::Acoustic => source == RangeSource::Acoustic,
                };
                if wanted {
                    self.runner.handle_range(now, sample);
                }
            }
            Observation::CommandResult { .. } => {}
        }
    }

    /// One control tick (call at the control rate). `truth_m`: the true wall distance if known.
    pub fn tick(&mut self, now: Instant, truth_m: Option<f64>) {
        if !self.started && self.session.flavour().is_some() && self.have_position && self.have_yaw
        {
            self.started = true;
            self.runner.start(now);
            self.session.engage(now);
        }
        if let Handshake::Failed(why) = self.session.handshake() {
            if !self.released {
                tracing::warn!("engaging failed: {why}");
                self.runner.controller_mut().stop(now);
            }
        }
        if self.started {
            if let Some(sp) = self.runner.tick(now, truth_m) {
                if !self.released {
                    self.session.send_setpoint(now, &sp);
                }
            }
        }
        self.report_implausible();
        let over = matches!(self.runner.state(), RunnerState::Finished | RunnerState::Aborted(_))
            || matches!(self.session.handshake(), Handshake::Failed(_));
        if over && !self.released {
            self.released = true;
            self.session.stop_streaming();
            // a pilot's mode change or a disarm is the pilot's decision: no mode command then
            let pilot = matches!(
                self.runner.state(),
                RunnerState::Aborted(
                    propsonar_control::DisengageReason::ModeChanged
                        | propsonar_control::DisengageReason::Disarmed
                )
            );
            if !pilot {
                self.session.release(now);
            }
        }
        // the session's timers (HEARTBEAT, retries, PX4 repetition) ride on the control tick, at
        // most one CONTROL_PERIOD late, as they always did: serving them at their own
        // AutopilotSession::poll_timeout would move command retries off the 50 ms grid
        self.session.handle_timeout(now);
    }

    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.session.poll_transmit()
    }

    /// Takes the first control tick at `at` instead of the epoch; later ticks stay on the
    /// [`CONTROL_PERIOD`] grid from the epoch (the virtual world's first step is one step in).
    pub fn first_tick_at(&mut self, at: Instant) {
        self.first_tick = Some(at);
    }

    /// When the next control tick is due.
    pub fn next_tick(&self) -> Instant {
        self.first_tick.unwrap_or(self.ticks.next())
    }

    /// The control tick if due at `now` (true when it ran), with the true wall distance if known.
    pub fn handle_tick(&mut self, now: Instant, truth_m: Option<f64>) -> bool {
        if let Some(first) = self.first_tick {
            if now < first {
                return false;
            }
            self.first_tick = None;
            while self.ticks.next() <= now {
                self.ticks.fire(now);
            }
        } else if !self.ticks.fire(now) {
            return false;
        }
        self.tick(now, truth_m);
        true
    }

    /// Tells the ground station once when the controller declares its sensor implausible.
    fn report_implausible(&mut self) {
        if self.implausible_reported {
            return;
        }
        if let Some(why) = self.runner.controller().implausible() {
            self.implausible_reported = true;
            let text = format!(
                "wall sensor implausible: drift {:.0} mm > {:.0} mm, holding",
                why.drift_m * 1000.0,
                why.bound_m * 1000.0
            );
            self.session.send_statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
        }
    }
}

impl Node for CompanionCore {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        CompanionCore::handle_message(self, now, header, message);
    }

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        let c = self.session.config();
        let id = (c.system_id, c.component_id);
        self.session.poll_transmit().map(|m| (id, m))
    }

    fn poll_timeout(&self) -> Option<Instant> {
        Some(self.next_tick())
    }

    fn handle_timeout(&mut self, now: Instant) {
        self.handle_tick(now, None);
    }

    fn done(&self) -> bool {
        self.released
    }
}
