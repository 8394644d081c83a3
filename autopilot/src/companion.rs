//! The companion's whole wall-hold job, sans-IO: the autopilot session (MAVLink edge) and the
//! mission runner (controller + log) wired together. Frames in, frames out, ticks from the caller.

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;

use propsonar_dialect::propsonar::MavSeverity;

use crate::session::{
    AutopilotSession, Handshake, Observation, RangeSource, ReleaseStatus, SessionConfig,
};
use propsonar_control::{ConfigError, ControllerConfig, Instant};

use propsonar_control::mission::runner::{MissionRunner, RunnerState};
use propsonar_control::mission::segments::Mission;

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
    pub fn release(&mut self, now_s: f64) {
        if self.released {
            return;
        }
        self.released = true;
        self.runner.controller_mut().stop(Instant::from_secs_f64(now_s));
        self.session.release(now_s);
    }

    /// A frame from the link.
    pub fn handle_message(&mut self, now_s: f64, header: &MavHeader, message: &MavMessage) {
        let Some(obs) = self.session.handle_message(now_s, header, message) else { return };
        match obs {
            Observation::Status(s) => self.runner.handle_status(Instant::from_secs_f64(now_s), s),
            Observation::Position(p) => {
                self.have_position = true;
                self.runner.handle_position(Instant::from_secs_f64(now_s), p);
            }
            Observation::Yaw(y) => {
                self.have_yaw = true;
                self.runner.handle_attitude(Instant::from_secs_f64(now_s), y);
            }
            Observation::Range { sample, source } => {
                if source == RangeSource::Rangefinder && sample.quality > 1 {
                    self.runner
                        .handle_rangefinder(Instant::from_secs_f64(now_s), sample.distance_m);
                }
                let wanted = match self.feedback {
                    Feedback::Rangefinder => source == RangeSource::Rangefinder,
                    Feedback::Acoustic => source == RangeSource::Acoustic,
                };
                if wanted {
                    self.runner.handle_range(Instant::from_secs_f64(now_s), sample);
                }
            }
            Observation::CommandResult { .. } => {}
        }
    }

    /// One control tick (call at the control rate). `truth_m`: the true wall distance if known.
    pub fn tick(&mut self, now_s: f64, truth_m: Option<f64>) {
        if !self.started && self.session.flavour().is_some() && self.have_position && self.have_yaw
        {
            self.started = true;
            self.runner.start(Instant::from_secs_f64(now_s));
            self.session.engage(now_s);
        }
        if let Handshake::Failed(why) = self.session.handshake() {
            if !self.released {
                tracing::warn!("engaging failed: {why}");
                self.runner.controller_mut().stop(Instant::from_secs_f64(now_s));
            }
        }
        if self.started {
            if let Some(sp) = self.runner.tick(Instant::from_secs_f64(now_s), truth_m) {
                if !self.released {
                    self.session.send_setpoint(now_s, &sp);
                }
            }
        }
        self.report_implausible(now_s);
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
                self.session.release(now_s);
            }
        }
        self.session.poll(now_s);
    }

    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.session.poll_transmit()
    }

    /// Tells the ground station once when the controller declares its sensor implausible.
    fn report_implausible(&mut self, _now_s: f64) {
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

impl propsonar_router::node::Component for CompanionCore {
    fn handle_message(&mut self, now_s: f64, header: &MavHeader, message: &MavMessage) {
        CompanionCore::handle_message(self, now_s, header, message);
    }

    fn tick(&mut self, now_s: f64) {
        CompanionCore::tick(self, now_s, None);
    }

    fn poll_transmit(&mut self) -> Option<((u8, u8), MavMessage)> {
        let c = self.session.config();
        let id = (c.system_id, c.component_id);
        self.session.poll_transmit().map(|m| (id, m))
    }

    fn done(&self) -> bool {
        self.released
    }
}
