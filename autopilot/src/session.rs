//! The controller's MAVLink edge, sans-IO: learns the autopilot and its flavour from HEARTBEAT,
//! turns frames into controller inputs, turns setpoints into SET_POSITION_TARGET_LOCAL_NED the way
//! each flavour accepts them, and runs the mode/arm handshake with COMMAND_LONG, COMMAND_ACK and
//! retries.
//!
//! ArduPilot GUIDED: BODY_OFFSET_NED position targets (default) or BODY_NED velocity targets; sent
//! when the controller has one (a repeated body offset would move the vehicle again). PX4
//! OFFBOARD: LOCAL_NED position targets streamed at `px4_stream_rate_hz` (>= 10 Hz), for at least
//! `px4_prestream_s` (>= 1 s) before DO_SET_MODE OFFBOARD is sent.
//!
//! Trust: the autopilot is the configured (sysid, compid), not whoever heartbeats first; ranges
//! come only from the configured sensors (and only signed frames when `require_signed_sensors`);
//! everything else is counted and logged (rate-limited), never used. With
//! `SessionConfig::full_range` the acoustic sensor's range is its PROPSONAR_RANGE (full
//! resolution) while that keeps coming, DISTANCE_SENSOR's centimetres otherwise
//! ([`crate::full_range`]).

use std::collections::VecDeque;

use propsonar_dialect::commands::command_long;
use propsonar_dialect::propsonar::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, MavSensorOrientation,
    MavSeverity, MavState, MavType, PositionTargetTypemask as Mask, DISTANCE_SENSOR_DATA,
    HEARTBEAT_DATA, PROPSONAR_RANGE_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use propsonar_dialect::MavHeader;

use crate::full_range::{full_range_sample, FULL_RANGE_FRESH_S};
use crate::modes::{
    companion_custom_mode, fallback_hold_custom_mode, hold_custom_mode, is_companion_mode,
    set_mode_params, Flavour,
};
use crate::streams::{StreamRequester, ATTITUDE_ID, F64_TIMER_SLACK, LOCAL_POSITION_NED_ID};
use propsonar_control::inputs::{LocalPosition, RangeSample, VehicleStatus};
use propsonar_control::setpoint::{Setpoint, SetpointKind};
use propsonar_time::Instant;

/// MAV_COMP_ID_ONBOARD_COMPUTER: the companion's component id (common.xml).
pub const COMPANION_COMPONENT_ID: u8 = 191;
/// DISTANCE_SENSOR signal_quality when the sender says 0 (unknown): accepted, middling.
const UNKNOWN_SIGNAL_QUALITY: u8 = 50;
/// cm^2 -> m^2.
const M2_PER_CM2: f64 = 1e-4;
/// MAV_COMP_ID_AUTOPILOT1.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
/// Component ids of the simulated acoustic sensor and rangefinder (`propsonar sitl`; the firmware's
/// default compid is MAV_COMP_ID_PERIPHERAL = 158 too).
pub const ACOUSTIC_SENSOR_COMPONENT_ID: u8 = 158;
pub const RANGEFINDER_COMPONENT_ID: u8 = 159;
/// Log foreign frames (unknown range senders, other autopilots) at most this often (s).
const FOREIGN_LOG_INTERVAL_S: f64 = 5.0;
/// Resend the hand-back mode command this often until it is acknowledged (s).
const RELEASE_RETRY_S: f64 = 0.25;
/// The hand-back counts as late after this long without ACK and HEARTBEAT confirmation (s).
pub const RELEASE_DEADLINE_S: f64 = 1.0;
/// Send attempts for the hand-back mode command (each flavour's hold mode, then its fallback).
const RELEASE_ATTEMPTS: u32 = 8;
/// Rate asked for LOCAL_POSITION_NED and ATTITUDE (Hz): the controller ticks at 20 Hz.
pub const STREAM_RATE_HZ: f64 = 20.0;

/// Session settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// Our system id (the vehicle's, so ground stations group us with it).
    pub system_id: u8,
    pub component_id: u8,
    /// Arm the vehicle if it is disarmed (SITL; a real flight is armed by the pilot).
    pub arm: bool,
    /// PX4: setpoint stream rate (Hz); PX4 wants > 2 Hz, the issue >= 10 Hz.
    pub px4_stream_rate_hz: f64,
    /// PX4: stream this long before asking for OFFBOARD (s).
    pub px4_prestream_s: f64,
    /// Resend a command that got no COMMAND_ACK after this long (s).
    pub command_timeout_s: f64,
    /// Give up on a command after this many sends.
    pub command_attempts: u32,
    /// The autopilot: (system id, component id). Only its HEARTBEAT, position, attitude and ACKs
    /// are used; other autopilots are counted and ignored.
    pub autopilot_id: (u8, u8),
    /// The acoustic sensor's (system id, component id).
    pub acoustic_sensor_id: (u8, u8),
    /// The optical rangefinder's (system id, component id).
    pub rangefinder_id: (u8, u8),
    /// Take DISTANCE_SENSOR only from signed frames (the link layer says which were signed).
    pub require_signed_sensors: bool,
    /// LOCAL_POSITION_NED / ATTITUDE rate asked from the autopilot (Hz).
    pub stream_rate_hz: f64,
    /// Control on the acoustic sensor's PROPSONAR_RANGE (float metres) while it comes, instead of
    /// DISTANCE_SENSOR's centimetres. Off by default: with it `propsonar demo`'s beam square
    /// error went from 1.7 mm to 44.9 mm (the cause is not found yet); PROPSONAR_RANGE from any
    /// other sender is counted as foreign either way.
    pub full_range: bool,
}

impl SessionConfig {
    /// Defaults for a vehicle with system id `system_id`: autopilot (sysid, 1), sensors
    /// (sysid, 158) and (sysid, 159), as `propsonar sitl` sends them.
    pub fn for_vehicle(system_id: u8) -> Self {
        SessionConfig {
            system_id,
            autopilot_id: (system_id, AUTOPILOT_COMPONENT_ID),
            acoustic_sensor_id: (system_id, ACOUSTIC_SENSOR_COMPONENT_ID),
            rangefinder_id: (system_id, RANGEFINDER_COMPONENT_ID),
            ..SessionConfig::default()
        }
    }
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig {
            system_id: 1,
            component_id: COMPANION_COMPONENT_ID,
            arm: true,
            px4_stream_rate_hz: 20.0,
            // PX4 needs 1 s; 0.3 s of margin for jitter on real links.
            px4_prestream_s: 1.3,
            command_timeout_s: 0.5,
            command_attempts: 6,
            autopilot_id: (1, AUTOPILOT_COMPONENT_ID),
            acoustic_sensor_id: (1, ACOUSTIC_SENSOR_COMPONENT_ID),
            rangefinder_id: (1, RANGEFINDER_COMPONENT_ID),
            require_signed_sensors: false,
            stream_rate_hz: STREAM_RATE_HZ,
            full_range: false,
        }
    }
}

/// Which configured sensor a range came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeSource {
    Acoustic,
    Rangefinder,
}

/// Frames the session refused to use, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ForeignCounters {
    /// DISTANCE_SENSOR or PROPSONAR_RANGE from a sender that is not a configured sensor (or
    /// unsigned when required).
    pub ranges: u64,
    /// HEARTBEAT of an autopilot that is not the configured one.
    pub autopilots: u64,
}

/// Where the hand-back is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReleaseStatus {
    /// Not asked for.
    NotRequested,
    /// Mode command sent at `since_s`; waiting for COMMAND_ACK and a HEARTBEAT in the hold mode.
    Pending { since_s: f64, acked: bool },
    /// ACK and HEARTBEAT both confirm the hold mode (`after_s` after the request).
    Confirmed { after_s: f64 },
    /// The autopilot refused every hold mode or never answered.
    Failed,
}

/// What a frame told us, for the controller / runner.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    Status(VehicleStatus),
    Position(LocalPosition),
    Yaw(f64),
    /// A forward DISTANCE_SENSOR from a configured sensor.
    Range {
        sample: RangeSample,
        source: RangeSource,
    },
    CommandResult {
        command: MavCmd,
        result: MavResult,
    },
}

/// Where the mode/arm handshake is.
#[derive(Debug, Clone, PartialEq)]
pub enum Handshake {
    Idle,
    /// PX4: streaming setpoints before asking for OFFBOARD.
    Streaming {
        since_s: f64,
    },
    SettingMode,
    Arming,
    /// The autopilot is in its companion mode (and armed if asked).
    Done,
    Failed(String),
    /// Handed back (or handing back) to a hold mode: see [`ReleaseStatus`].
    Released,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    command: MavCmd,
    params: [f32; 7],
    sent_at_s: f64,
    attempts: u32,
    timeout_s: f64,
    max_attempts: u32,
}

/// Rate-limited warning about frames we do not use.
#[derive(Debug, Clone, Copy, Default)]
struct ForeignLog {
    next_log_s: f64,
    unlogged: u64,
}

impl ForeignLog {
    /// Counts one; true when it is time to log (first one, then every FOREIGN_LOG_INTERVAL_S).
    fn due(&mut self, now_s: f64) -> Option<u64> {
        self.unlogged += 1;
        if now_s < self.next_log_s {
            return None;
        }
        self.next_log_s = now_s + FOREIGN_LOG_INTERVAL_S;
        Some(std::mem::take(&mut self.unlogged))
    }
}

/// The companion's side of the autopilot link.
#[derive(Debug)]
pub struct AutopilotSession {
    config: SessionConfig,
    autopilot: Option<(u8, u8, Flavour)>,
    status: Option<VehicleStatus>,
    handshake: Handshake,
    pending: Option<Pending>,
    last_setpoint: Option<SET_POSITION_TARGET_LOCAL_NED_DATA>,
    last_setpoint_s: f64,
    first_stream_s: Option<f64>,
    next_heartbeat_s: f64,
    outbox: VecDeque<MavMessage>,
    sent_setpoints: u64,
    custom_mode: Option<u32>,
    release: ReleaseStatus,
    release_modes: Vec<u32>,
    streams: StreamRequester,
    foreign: ForeignCounters,
    foreign_range_log: ForeignLog,
    foreign_autopilot_log: ForeignLog,
    /// When the acoustic sensor's last PROPSONAR_RANGE was used (s).
    full_range_s: Option<f64>,
    full_ranges: u64,
}

impl AutopilotSession {
    pub fn new(config: SessionConfig) -> Self {
        let streams = StreamRequester::position_and_attitude(config.stream_rate_hz, "mission");
        AutopilotSession {
            config,
            autopilot: None,
            status: None,
            handshake: Handshake::Idle,
            pending: None,
            last_setpoint: None,
            last_setpoint_s: f64::NEG_INFINITY,
            first_stream_s: None,
            next_heartbeat_s: 0.0,
            outbox: VecDeque::new(),
            sent_setpoints: 0,
            custom_mode: None,
            release: ReleaseStatus::NotRequested,
            release_modes: Vec::new(),
            streams,
            foreign: ForeignCounters::default(),
            foreign_range_log: ForeignLog::default(),
            foreign_autopilot_log: ForeignLog::default(),
            full_range_s: None,
            full_ranges: 0,
        }
    }

    /// Frames refused so far.
    pub fn foreign(&self) -> ForeignCounters {
        self.foreign
    }

    /// PROPSONAR_RANGE samples used so far (the rest of the acoustic ranges were DISTANCE_SENSOR).
    pub fn full_ranges(&self) -> u64 {
        self.full_ranges
    }

    /// The hand-back's progress.
    pub fn release_status(&self) -> ReleaseStatus {
        self.release
    }

    /// The stream requests towards the autopilot.
    pub fn streams(&self) -> &StreamRequester {
        &self.streams
    }

    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The autopilot's flavour, once its HEARTBEAT was seen.
    pub fn flavour(&self) -> Option<Flavour> {
        self.autopilot.map(|a| a.2)
    }

    /// The autopilot's (system id, component id), once seen.
    pub fn autopilot_id(&self) -> Option<(u8, u8)> {
        self.autopilot.map(|a| (a.0, a.1))
    }

    pub fn handshake(&self) -> &Handshake {
        &self.handshake
    }

    pub fn sent_setpoints(&self) -> u64 {
        self.sent_setpoints
    }

    /// Header for our next frame (the caller's framer numbers the sequence).
    pub fn header(&self) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.config.system_id),
            component_id: self.config.component_id,
            sequence: 0,
        }
    }

    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// A frame from the link (not signed, or the link does not say).
    pub fn handle_message(
        &mut self,
        now: Instant,
        header: &MavHeader,
        message: &MavMessage,
    ) -> Option<Observation> {
        self.handle_frame(now, header, message, false)
    }

    /// A frame from the link; `signed`: the link layer checked its MAVLink 2 signature.
    pub fn handle_frame(
        &mut self,
        now: Instant,
        header: &MavHeader,
        message: &MavMessage,
        signed: bool,
    ) -> Option<Observation> {
        let now_s = now.as_secs_f64();
        let sender = (u8::try_from(header.system_id).ok()?, header.component_id);
        if let MavMessage::HEARTBEAT(hb) = message {
            return self.handle_heartbeat(now_s, sender, hb);
        }
        if let MavMessage::DISTANCE_SENSOR(ds) = message {
            return self.handle_range(now_s, sender, signed, ds);
        }
        if let MavMessage::PROPSONAR_RANGE(r) = message {
            return self.handle_full_range(now_s, sender, signed, r);
        }
        let (sys, comp, _) = self.autopilot?;
        if sender != (sys, comp) {
            return None;
        }
        match message {
            MavMessage::LOCAL_POSITION_NED(p) => {
                self.streams.saw(now, LOCAL_POSITION_NED_ID);
                Some(Observation::Position(LocalPosition {
                    position_ned_m: [f64::from(p.x), f64::from(p.y), f64::from(p.z)],
                    velocity_ned_m_s: [f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)],
                }))
            }
            MavMessage::ATTITUDE(a) => {
                self.streams.saw(now, ATTITUDE_ID);
                Some(Observation::Yaw(f64::from(a.yaw)))
            }
            MavMessage::COMMAND_ACK(ack) => {
                if ack.target_system != 0 && ack.target_system != self.config.system_id {
                    return None;
                }
                self.handle_ack(now_s, ack.command, ack.result);
                Some(Observation::CommandResult { command: ack.command, result: ack.result })
            }
            _ => None,
        }
    }

    /// DISTANCE_SENSOR: used only from a configured sensor (signed if required); the autopilot's
    /// own re-publication of its rangefinders is ignored quietly, anything else counted.
    fn handle_range(
        &mut self,
        now_s: f64,
        sender: (u8, u8),
        signed: bool,
        ds: &DISTANCE_SENSOR_DATA,
    ) -> Option<Observation> {
        if sender == self.config.autopilot_id {
            return None;
        }
        let source = if sender == self.config.acoustic_sensor_id {
            Some(RangeSource::Acoustic)
        } else if sender == self.config.rangefinder_id {
            Some(RangeSource::Rangefinder)
        } else {
            None
        };
        let trusted = signed || !self.config.require_signed_sensors;
        match source {
            Some(RangeSource::Acoustic)
                if trusted
                    && self.full_range_s.is_some_and(|t| now_s - t <= FULL_RANGE_FRESH_S) =>
            {
                None // the same estimate as the PROPSONAR_RANGE beside it, in centimetres
            }
            Some(source) if trusted => range_observation(ds, source),
            _ => self.foreign_range(now_s, sender, signed, "DISTANCE_SENSOR"),
        }
    }

    /// PROPSONAR_RANGE: the acoustic sensor's full-resolution range, used only from the configured
    /// acoustic sensor (signed if required); from anyone else counted and logged, never used.
    fn handle_full_range(
        &mut self,
        now_s: f64,
        sender: (u8, u8),
        signed: bool,
        r: &PROPSONAR_RANGE_DATA,
    ) -> Option<Observation> {
        let trusted = signed || !self.config.require_signed_sensors;
        if sender != self.config.acoustic_sensor_id || !trusted {
            return self.foreign_range(now_s, sender, signed, "PROPSONAR_RANGE");
        }
        if !self.config.full_range {
            return None; // the configured sensor's, but control runs on DISTANCE_SENSOR
        }
        let sample = full_range_sample(r)?;
        self.full_range_s = Some(now_s);
        self.full_ranges += 1;
        Some(Observation::Range { sample, source: RangeSource::Acoustic })
    }

    /// Counts (and, rate-limited, logs) a range from a sender that is not a configured sensor.
    fn foreign_range(
        &mut self,
        now_s: f64,
        sender: (u8, u8),
        signed: bool,
        kind: &'static str,
    ) -> Option<Observation> {
        self.foreign.ranges += 1;
        if let Some(n) = self.foreign_range_log.due(now_s) {
            tracing::warn!(
                system_id = sender.0,
                component_id = sender.1,
                signed,
                unused_since_last_log = n,
                total = self.foreign.ranges,
                "{kind} from a sender that is not the configured sensor: not used"
            );
        }
        None
    }

    fn handle_heartbeat(
        &mut self,
        now_s: f64,
        sender: (u8, u8),
        hb: &HEARTBEAT_DATA,
    ) -> Option<Observation> {
        let flavour = Flavour::from_autopilot(hb.autopilot)?;
        if sender != self.config.autopilot_id {
            self.foreign.autopilots += 1;
            if let Some(n) = self.foreign_autopilot_log.due(now_s) {
                tracing::warn!(
                    system_id = sender.0,
                    component_id = sender.1,
                    %flavour,
                    unused_since_last_log = n,
                    configured = ?self.config.autopilot_id,
                    "HEARTBEAT of an autopilot that is not the configured one: ignored"
                );
            }
            return None;
        }
        if self.autopilot.is_none() {
            tracing::info!(system_id = sender.0, component_id = sender.1, %flavour, "autopilot found");
        }
        self.autopilot = Some((sender.0, sender.1, flavour));
        self.streams.set_target(sender.0, sender.1, flavour);
        self.custom_mode = Some(hb.custom_mode);
        self.check_release(now_s);
        let status = VehicleStatus {
            armed: hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            companion_mode: is_companion_mode(flavour, hb.custom_mode),
        };
        self.status = Some(status);
        Some(Observation::Status(status))
    }

    /// Starts the handshake: PX4 streams first; ArduPilot asks for GUIDED at once.
    pub fn engage(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        let Some(flavour) = self.flavour() else { return };
        self.handshake = match flavour {
            Flavour::Px4 => Handshake::Streaming { since_s: now_s },
            Flavour::ArduPilot => Handshake::SettingMode,
        };
        self.first_stream_s = None;
        if flavour == Flavour::ArduPilot {
            self.request_mode(now_s, companion_custom_mode(flavour));
        }
    }

    /// Hands the vehicle back: stops streaming setpoints and asks for the flavour's hold mode
    /// (ArduPilot LOITER, then BRAKE if refused; PX4 AUTO.LOITER, then POSCTL), resending until
    /// COMMAND_ACK accepts it; [`Self::release_status`] reports when a HEARTBEAT confirms it.
    pub fn release(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        self.stop_streaming();
        if matches!(self.release, ReleaseStatus::Pending { .. } | ReleaseStatus::Confirmed { .. }) {
            return;
        }
        self.handshake = Handshake::Released;
        let Some(flavour) = self.flavour() else {
            self.release = ReleaseStatus::Failed;
            return;
        };
        self.release = ReleaseStatus::Pending { since_s: now_s, acked: false };
        self.release_modes = vec![fallback_hold_custom_mode(flavour), hold_custom_mode(flavour)];
        self.request_next_hold_mode(now_s);
    }

    /// Asks for the next hold mode in the list; the release fails when none is left.
    fn request_next_hold_mode(&mut self, now_s: f64) {
        let (Some(flavour), Some(mode)) = (self.flavour(), self.release_modes.pop()) else {
            self.release = ReleaseStatus::Failed;
            tracing::warn!("hand-back failed: the autopilot refused every hold mode");
            return;
        };
        let (p2, p3) = set_mode_params(flavour, mode);
        let base = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
        let params = [base, p2, p3, 0.0, 0.0, 0.0, 0.0];
        self.pending = Some(Pending {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            params,
            sent_at_s: now_s,
            attempts: 1,
            timeout_s: RELEASE_RETRY_S,
            max_attempts: RELEASE_ATTEMPTS,
        });
        self.push_command(MavCmd::MAV_CMD_DO_SET_MODE, params, 0);
    }

    /// Confirmed once the mode command was accepted and a HEARTBEAT shows a mode that is not the
    /// companion mode.
    fn check_release(&mut self, now_s: f64) {
        let ReleaseStatus::Pending { since_s, acked: true } = self.release else { return };
        let (Some(flavour), Some(mode)) = (self.flavour(), self.custom_mode) else { return };
        if !is_companion_mode(flavour, mode) {
            let after_s = now_s - since_s;
            self.release = ReleaseStatus::Confirmed { after_s };
            if after_s > RELEASE_DEADLINE_S {
                tracing::warn!(after_s, "hand-back confirmed late");
            } else {
                tracing::info!(after_s, custom_mode = mode, "handed back to a hold mode");
            }
        }
    }

    fn request_mode(&mut self, now_s: f64, custom_mode: u32) {
        let Some(flavour) = self.flavour() else { return };
        let (p2, p3) = set_mode_params(flavour, custom_mode);
        let base = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
        self.send_command(now_s, MavCmd::MAV_CMD_DO_SET_MODE, [base, p2, p3, 0.0, 0.0, 0.0, 0.0]);
    }

    fn send_command(&mut self, now_s: f64, command: MavCmd, params: [f32; 7]) {
        self.pending = Some(Pending {
            command,
            params,
            sent_at_s: now_s,
            attempts: 1,
            timeout_s: self.config.command_timeout_s,
            max_attempts: self.config.command_attempts,
        });
        self.push_command(command, params, 0);
    }

    /// A STATUSTEXT to the ground station (truncated to the message's 50 bytes).
    pub fn send_statustext(&mut self, severity: MavSeverity, text: &str) {
        let mut bytes = [0u8; 50];
        for (b, c) in bytes.iter_mut().zip(text.bytes()) {
            *b = c;
        }
        let data = STATUSTEXT_DATA { severity, text: bytes.into(), ..Default::default() };
        self.outbox.push_back(MavMessage::STATUSTEXT(data));
    }

    fn push_command(&mut self, command: MavCmd, params: [f32; 7], confirmation: u8) {
        let Some((sys, comp, _)) = self.autopilot else { return };
        let data = command_long(command, (sys, comp), params, confirmation);
        self.outbox.push_back(MavMessage::COMMAND_LONG(data));
    }

    fn handle_ack(&mut self, now_s: f64, command: MavCmd, result: MavResult) {
        let Some(p) = self.pending else { return };
        if p.command != command {
            return;
        }
        let releasing = matches!(self.release, ReleaseStatus::Pending { .. });
        match result {
            MavResult::MAV_RESULT_ACCEPTED => {
                self.pending = None;
                if let ReleaseStatus::Pending { since_s, .. } = self.release {
                    self.release = ReleaseStatus::Pending { since_s, acked: true };
                    self.check_release(now_s);
                } else {
                    self.advance_handshake(now_s);
                }
            }
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED | MavResult::MAV_RESULT_IN_PROGRESS => {
                tracing::warn!(?command, ?result, "command not done yet; will retry");
                // retry after the timeout, counting the attempt
                self.pending = Some(Pending { sent_at_s: now_s, ..p });
            }
            other => {
                self.pending = None;
                let why = format!("{command:?} refused: {other:?}");
                tracing::warn!("{why}");
                if releasing {
                    self.request_next_hold_mode(now_s);
                } else if self.handshake != Handshake::Released {
                    self.handshake = Handshake::Failed(why);
                }
            }
        }
    }

    fn advance_handshake(&mut self, now_s: f64) {
        match self.handshake {
            Handshake::SettingMode => {
                let armed = self.status.is_some_and(|s| s.armed);
                if self.config.arm && !armed {
                    self.handshake = Handshake::Arming;
                    self.send_command(
                        now_s,
                        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    );
                } else {
                    self.handshake = Handshake::Done;
                }
            }
            Handshake::Arming => self.handshake = Handshake::Done,
            _ => {}
        }
    }

    /// The controller's setpoint for the autopilot.
    pub fn send_setpoint(&mut self, now: Instant, setpoint: &Setpoint) {
        let now_s = now.as_secs_f64();
        let Some((sys, comp, flavour)) = self.autopilot else { return };
        let msg = setpoint_message(flavour, setpoint, sys, comp, (now_s * 1000.0) as u32);
        self.last_setpoint = Some(msg.clone());
        self.push_setpoint(now_s, msg);
    }

    fn push_setpoint(&mut self, now_s: f64, msg: SET_POSITION_TARGET_LOCAL_NED_DATA) {
        self.first_stream_s.get_or_insert(now_s);
        self.last_setpoint_s = now_s;
        self.sent_setpoints += 1;
        self.outbox.push_back(MavMessage::SET_POSITION_TARGET_LOCAL_NED(msg));
    }

    /// Stops streaming (mission over or controller disengaged).
    pub fn stop_streaming(&mut self) {
        self.last_setpoint = None;
    }

    /// When [`Self::handle_timeout`] next has work: our HEARTBEAT, the stream requests, PX4's
    /// setpoint repetition and pre-stream, a command's retry or give-up. Always armed (the
    /// HEARTBEAT); a call before it does nothing that a call at it would not.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let at = Instant::at_or_after_secs_f64;
        let mut due = at(self.next_heartbeat_s);
        if let Some(t) = self.streams.poll_timeout() {
            due = due.min(t);
        }
        if self.flavour() == Some(Flavour::Px4) {
            if self.last_setpoint.is_some() {
                let repeat_s = self.last_setpoint_s + 1.0 / self.config.px4_stream_rate_hz;
                due = due.min(at(repeat_s - 1e-9) + F64_TIMER_SLACK);
            }
            if let (Handshake::Streaming { since_s }, Some(t0)) =
                (&self.handshake, self.first_stream_s)
            {
                due = due.min(at(t0.max(*since_s) + self.config.px4_prestream_s) + F64_TIMER_SLACK);
            }
        }
        if let Some(p) = self.pending {
            due = due.min(at(p.sent_at_s + p.timeout_s) + F64_TIMER_SLACK);
        }
        Some(due)
    }

    /// Timers: our HEARTBEAT, PX4 stream repetition, the PX4 pre-stream, command retries.
    pub fn handle_timeout(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        if now_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = now_s + 1.0;
            self.outbox.push_back(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        let outbox = &mut self.outbox;
        self.streams.poll(now, |m| outbox.push_back(m));
        let Some(flavour) = self.flavour() else { return };
        if flavour == Flavour::Px4 {
            if let Some(mut msg) = self.last_setpoint.clone() {
                if now_s - self.last_setpoint_s >= 1.0 / self.config.px4_stream_rate_hz - 1e-9 {
                    msg.time_boot_ms = (now_s * 1000.0) as u32;
                    self.push_setpoint(now_s, msg);
                }
            }
            if let Handshake::Streaming { since_s } = self.handshake {
                let streamed_s = self.first_stream_s.map_or(0.0, |t0| now_s - t0.max(since_s));
                if streamed_s >= self.config.px4_prestream_s {
                    self.handshake = Handshake::SettingMode;
                    self.request_mode(now_s, companion_custom_mode(flavour));
                }
            }
        }
        if let Some(p) = self.pending {
            if now_s - p.sent_at_s >= p.timeout_s {
                if p.attempts >= p.max_attempts {
                    self.pending = None;
                    let why =
                        format!("{:?}: no COMMAND_ACK after {} attempts", p.command, p.attempts);
                    tracing::warn!("{why}");
                    if matches!(self.release, ReleaseStatus::Pending { .. }) {
                        self.release = ReleaseStatus::Failed;
                    } else if self.handshake != Handshake::Released {
                        self.handshake = Handshake::Failed(why);
                    }
                } else {
                    tracing::debug!(command = ?p.command, attempt = p.attempts + 1, "resending command");
                    self.pending =
                        Some(Pending { sent_at_s: now_s, attempts: p.attempts + 1, ..p });
                    // MAVLink command protocol: confirmation counts retransmissions.
                    self.push_command(p.command, p.params, p.attempts.min(255) as u8);
                }
            }
        }
    }
}

/// Type masks (common.xml POSITION_TARGET_TYPEMASK).
fn ignore_velocity() -> Mask {
    Mask::POSITION_TARGET_TYPEMASK_VX_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_VY_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_VZ_IGNORE
}
fn ignore_position() -> Mask {
    Mask::POSITION_TARGET_TYPEMASK_X_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_Z_IGNORE
}
fn ignore_accel() -> Mask {
    Mask::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | Mask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
}

/// SET_POSITION_TARGET_LOCAL_NED for one setpoint, the way `flavour` accepts it.
// BODY_NED / BODY_OFFSET_NED are deprecated in common.xml but are what ArduPilot GUIDED takes.
#[allow(deprecated)]
pub fn setpoint_message(
    flavour: Flavour,
    setpoint: &Setpoint,
    target_system: u8,
    target_component: u8,
    time_boot_ms: u32,
) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
    let mut m = SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        target_system,
        target_component,
        ..Default::default()
    };
    let no_yaw =
        Mask::POSITION_TARGET_TYPEMASK_YAW_IGNORE | Mask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    match (flavour, setpoint.kind) {
        (Flavour::ArduPilot, SetpointKind::Position { body_offset_m, .. }) => {
            m.coordinate_frame = MavFrame::MAV_FRAME_BODY_OFFSET_NED;
            m.type_mask = ignore_velocity() | ignore_accel() | no_yaw;
            [m.x, m.y, m.z] = body_offset_m.map(|v| v as f32);
        }
        (Flavour::ArduPilot, SetpointKind::Velocity { forward_m_s, .. }) => {
            m.coordinate_frame = MavFrame::MAV_FRAME_BODY_NED;
            m.type_mask = ignore_position() | ignore_accel() | no_yaw;
            m.vx = forward_m_s as f32;
        }
        (Flavour::Px4, kind) => {
            // LOCAL_NED with the heading held (PX4 offboard takes yaw, ignores the yaw rate)
            m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_NED;
            m.yaw = setpoint.yaw_rad as f32;
            let ignored = match kind {
                SetpointKind::Position { target_ned_m, .. } => {
                    [m.x, m.y, m.z] = target_ned_m.map(|v| v as f32);
                    ignore_velocity()
                }
                SetpointKind::Velocity { velocity_ned_m_s, .. } => {
                    [m.vx, m.vy, m.vz] = velocity_ned_m_s.map(|v| v as f32);
                    ignore_position()
                }
            };
            m.type_mask = ignored | ignore_accel() | Mask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
        }
    }
    m
}

/// A forward DISTANCE_SENSOR as a range sample; out-of-range readings come back as quality 1.
fn range_observation(ds: &DISTANCE_SENSOR_DATA, source: RangeSource) -> Option<Observation> {
    if ds.orientation != MavSensorOrientation::MAV_SENSOR_ROTATION_NONE {
        return None;
    }
    let in_range = ds.current_distance >= ds.min_distance && ds.current_distance <= ds.max_distance;
    let quality = match ds.signal_quality {
        _ if !in_range => 1,
        0 => UNKNOWN_SIGNAL_QUALITY,
        q => q.min(100),
    };
    let variance_m2 = (ds.covariance != u8::MAX).then(|| f64::from(ds.covariance) * M2_PER_CM2);
    Some(Observation::Range {
        sample: RangeSample {
            distance_m: f64::from(ds.current_distance) / 100.0,
            quality,
            variance_m2,
        },
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_control::events::HoldReason;

    fn at(now_s: f64) -> Instant {
        Instant::from_secs_f64(now_s)
    }

    fn heartbeat(autopilot: MavAutopilot, custom_mode: u32, armed: bool) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn autopilot_header() -> MavHeader {
        MavHeader { system_id: 1, component_id: 1, sequence: 0 }
    }

    fn hold() -> Setpoint {
        Setpoint {
            kind: SetpointKind::Position {
                body_offset_m: [0.0; 3],
                target_ned_m: [1.0, 2.0, -3.0],
            },
            yaw_rad: 0.5,
            commanded_distance_m: None,
            hold: Some(HoldReason::Priming),
        }
    }

    fn drain(s: &mut AutopilotSession) -> Vec<MavMessage> {
        std::iter::from_fn(|| s.poll_transmit()).collect()
    }

    #[test]
    fn px4_streams_for_the_prestream_time_before_asking_for_offboard_and_retries() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        let obs = s.handle_message(
            at(0.0),
            &autopilot_header(),
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, 3 << 16, true),
        );
        assert_eq!(
            obs,
            Some(Observation::Status(VehicleStatus { armed: true, companion_mode: false }))
        );
        assert_eq!(s.flavour(), Some(Flavour::Px4));
        s.engage(at(0.0));
        let mut t = 0.0;
        let mut first_mode_request = None;
        let mut setpoints = 0;
        // 1.3 s of pre-stream, then 6 attempts 0.5 s apart
        while t < 6.0 {
            if t == 0.0 {
                s.send_setpoint(at(t), &hold());
            }
            s.handle_timeout(at(t));
            for m in drain(&mut s) {
                match m {
                    MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                        setpoints += 1;
                        assert_eq!(sp.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
                        assert_eq!((sp.x, sp.y, sp.z, sp.yaw), (1.0, 2.0, -3.0, 0.5));
                    }
                    MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE => {
                        first_mode_request.get_or_insert((t, setpoints));
                        assert_eq!((c.param2, c.target_system), (6.0, 1));
                    }
                    _ => {}
                }
            }
            t += 0.01;
        }
        let (at, streamed) = first_mode_request.expect("asked for OFFBOARD");
        assert!(at >= 1.0, "asked after {at} s");
        assert!(f64::from(streamed) >= 10.0 * at, "{streamed} setpoints in {at} s: below 10 Hz");
        // no ACK: the request is resent until the attempts run out, then the handshake fails
        assert!(matches!(s.handshake(), Handshake::Failed(_)), "{:?}", s.handshake());
    }

    #[test]
    #[allow(deprecated)]
    fn ardupilot_gets_guided_then_arm_and_body_offset_targets_not_repeated() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        s.handle_message(
            at(0.0),
            &autopilot_header(),
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 5, false),
        );
        s.engage(at(0.0));
        let msgs = drain(&mut s);
        assert!(msgs.iter().any(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE && c.param2 == 4.0)));
        let ack = |command| {
            MavMessage::COMMAND_ACK(propsonar_dialect::propsonar::COMMAND_ACK_DATA {
                command,
                result: MavResult::MAV_RESULT_ACCEPTED,
                target_system: 1,
                target_component: COMPANION_COMPONENT_ID,
                ..Default::default()
            })
        };
        s.handle_message(at(0.1), &autopilot_header(), &ack(MavCmd::MAV_CMD_DO_SET_MODE));
        assert_eq!(s.handshake(), &Handshake::Arming);
        assert!(drain(&mut s).iter().any(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM && c.param1 == 1.0)));
        s.handle_message(at(0.2), &autopilot_header(), &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM));
        assert_eq!(s.handshake(), &Handshake::Done);
        s.send_setpoint(at(0.3), &hold());
        for t in [0.35, 0.4, 0.5, 0.9] {
            s.handle_timeout(at(t));
        }
        let sps: Vec<_> = drain(&mut s)
            .into_iter()
            .filter_map(|m| match m {
                MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => Some(sp),
                _ => None,
            })
            .collect();
        assert_eq!(sps.len(), 1, "a body offset must not be repeated");
        assert_eq!(sps[0].coordinate_frame, MavFrame::MAV_FRAME_BODY_OFFSET_NED);
    }

    #[test]
    fn distance_sensor_becomes_a_range_sample() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        let ds = DISTANCE_SENSOR_DATA {
            current_distance: 15,
            min_distance: 5,
            max_distance: 200,
            signal_quality: 80,
            covariance: 4,
            mavtype:
                propsonar_dialect::propsonar::MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
            ..Default::default()
        };
        let obs = s.handle_message(
            at(0.0),
            &MavHeader { system_id: 1, component_id: 158, sequence: 0 },
            &MavMessage::DISTANCE_SENSOR(ds.clone()),
        );
        let Some(Observation::Range { sample, source }) = obs else { panic!("{obs:?}") };
        assert_eq!(source, RangeSource::Acoustic);
        assert!((sample.distance_m - 0.15).abs() < 1e-12 && sample.quality == 80);
        assert!((sample.variance_m2.expect("known") - 4e-4).abs() < 1e-12);
        let far = DISTANCE_SENSOR_DATA { current_distance: 201, ..ds };
        let obs = s.handle_message(
            at(0.0),
            &MavHeader { system_id: 1, component_id: 158, sequence: 0 },
            &MavMessage::DISTANCE_SENSOR(far),
        );
        assert!(
            matches!(obs, Some(Observation::Range { sample, .. }) if sample.quality == 1),
            "out of range is invalid"
        );
    }

    fn ds(cm: u16) -> MavMessage {
        MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
            current_distance: cm,
            min_distance: 5,
            max_distance: 200,
            signal_quality: 90,
            ..Default::default()
        })
    }

    fn from(system_id: u32, component_id: u8) -> MavHeader {
        MavHeader { system_id, component_id, sequence: 0 }
    }

    #[test]
    fn ranges_only_from_the_configured_sensors_others_counted() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        // an outside peer, a sensor on another vehicle, the right compid on the wrong sysid
        for h in [from(42, 158), from(2, 158), from(1, 160), from(255, 190)] {
            assert_eq!(s.handle_message(at(0.0), &h, &ds(30)), None, "{h:?}");
        }
        assert_eq!(s.foreign().ranges, 4);
        let acoustic = s.handle_message(at(0.1), &from(1, 158), &ds(30));
        assert!(matches!(acoustic, Some(Observation::Range { source: RangeSource::Acoustic, .. })));
        let laser = s.handle_message(at(0.1), &from(1, 159), &ds(30));
        assert!(matches!(laser, Some(Observation::Range { source: RangeSource::Rangefinder, .. })));
        // the autopilot's own DISTANCE_SENSOR stream: ignored, not counted as foreign
        assert_eq!(s.handle_message(at(0.2), &autopilot_header(), &ds(30)), None);
        assert_eq!(s.foreign().ranges, 4);
        // configured ids elsewhere
        let cfg = SessionConfig { acoustic_sensor_id: (7, 42), ..SessionConfig::for_vehicle(7) };
        let mut s = AutopilotSession::new(cfg);
        assert_eq!(s.handle_message(at(0.0), &from(1, 158), &ds(30)), None);
        assert!(s.handle_message(at(0.0), &from(7, 42), &ds(30)).is_some());
    }

    #[test]
    fn signed_sensors_required_means_unsigned_frames_are_not_used() {
        let cfg = SessionConfig { require_signed_sensors: true, ..SessionConfig::default() };
        let mut s = AutopilotSession::new(cfg);
        assert_eq!(s.handle_frame(at(0.0), &from(1, 158), &ds(30), false), None);
        assert_eq!(s.foreign().ranges, 1);
        assert!(s.handle_frame(at(0.0), &from(1, 158), &ds(30), true).is_some());
    }

    fn full_range(distance_m: f32) -> MavMessage {
        MavMessage::PROPSONAR_RANGE(PROPSONAR_RANGE_DATA {
            distance_m,
            distance_std_m: 0.002,
            quality: 90,
            reflector_count: 1,
            ..Default::default()
        })
    }

    /// With PROPSONAR_RANGE beside each DISTANCE_SENSOR, control runs on the float metres: the
    /// centimetre copy is not used while PROPSONAR_RANGE keeps coming, and is used again once it
    /// stops (an older firmware, a lost stream).
    #[test]
    fn the_acoustic_range_comes_from_propsonar_range_when_present() {
        let mut s =
            AutopilotSession::new(SessionConfig { full_range: true, ..SessionConfig::default() });
        let sensor = from(1, 158);
        let Some(Observation::Range { sample, source }) =
            s.handle_message(at(0.0), &sensor, &full_range(0.1234))
        else {
            panic!("PROPSONAR_RANGE from the sensor is a range")
        };
        assert_eq!(source, RangeSource::Acoustic);
        assert!((sample.distance_m - 0.1234).abs() < 1e-6, "full resolution: {sample:?}");
        assert!((sample.variance_m2.expect("known") - 4e-6).abs() < 1e-9);
        assert_eq!(s.handle_message(at(0.01), &sensor, &ds(12)), None, "the cm copy is not used");
        assert_eq!(s.full_ranges(), 1);
        // the rangefinder's DISTANCE_SENSOR is another sensor: still used
        assert!(s.handle_message(at(0.02), &from(1, 159), &ds(12)).is_some());
        // PROPSONAR_RANGE stops: DISTANCE_SENSOR's centimetres again
        let later = at(FULL_RANGE_FRESH_S + 0.1);
        let Some(Observation::Range { sample, .. }) = s.handle_message(later, &sensor, &ds(12))
        else {
            panic!("DISTANCE_SENSOR is used without PROPSONAR_RANGE")
        };
        assert!((sample.distance_m - 0.12).abs() < 1e-12);
        assert_eq!(s.foreign().ranges, 0);
        // no detection: an invalid sample, never a distance
        let none = MavMessage::PROPSONAR_RANGE(PROPSONAR_RANGE_DATA {
            distance_m: f32::NAN,
            ..Default::default()
        });
        let obs = s.handle_message(at(2.0), &sensor, &none);
        assert!(
            matches!(obs, Some(Observation::Range { sample, .. }) if sample.quality == 1 && sample.distance_m.is_nan()),
            "{obs:?}"
        );
    }

    /// Without PROPSONAR_RANGE (another sensor, an older firmware), DISTANCE_SENSOR's centimetres.
    #[test]
    fn without_propsonar_range_the_distance_sensor_centimetres_are_used() {
        let mut s =
            AutopilotSession::new(SessionConfig { full_range: true, ..SessionConfig::default() });
        for i in 0..5 {
            let obs = s.handle_message(at(0.05 * f64::from(i)), &from(1, 158), &ds(31));
            assert!(
                matches!(obs, Some(Observation::Range { sample, .. }) if (sample.distance_m - 0.31).abs() < 1e-12),
                "{obs:?}"
            );
        }
        assert_eq!(s.full_ranges(), 0);
        // off (the default): the sensor's PROPSONAR_RANGE is not used, nor counted as foreign
        let mut s = AutopilotSession::new(SessionConfig::default());
        assert_eq!(s.handle_message(at(0.0), &from(1, 158), &full_range(0.1234)), None);
        assert!(s.handle_message(at(0.01), &from(1, 158), &ds(12)).is_some());
        assert_eq!((s.full_ranges(), s.foreign().ranges), (0, 0));
    }

    /// A PROPSONAR_RANGE from anyone but the configured acoustic sensor is counted and never used,
    /// and does not silence the real sensor's DISTANCE_SENSOR either.
    #[test]
    fn a_forged_propsonar_range_is_counted_and_ignored() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        for h in [from(42, 158), from(1, 159), from(1, 160), from(255, 190), autopilot_header()] {
            assert_eq!(s.handle_message(at(0.0), &h, &full_range(0.01)), None, "{h:?}");
        }
        assert_eq!(s.foreign().ranges, 5);
        assert_eq!(s.full_ranges(), 0);
        let real = s.handle_message(at(0.01), &from(1, 158), &ds(30));
        assert!(
            matches!(real, Some(Observation::Range { sample, .. }) if (sample.distance_m - 0.30).abs() < 1e-12),
            "{real:?}"
        );
        // unsigned where signing is required: not used either
        let cfg = SessionConfig {
            require_signed_sensors: true,
            full_range: true,
            ..SessionConfig::default()
        };
        let mut s = AutopilotSession::new(cfg);
        assert_eq!(s.handle_frame(at(0.0), &from(1, 158), &full_range(0.2), false), None);
        assert_eq!(s.foreign().ranges, 1);
        assert!(s.handle_frame(at(0.0), &from(1, 158), &full_range(0.2), true).is_some());
    }

    #[test]
    fn an_impostor_autopilot_heartbeating_first_is_not_adopted() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        let hb = heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 4, true);
        // a second vehicle (or a spoofer) on the same network heartbeats first
        assert_eq!(s.handle_message(at(0.0), &from(2, 1), &hb), None);
        assert_eq!(s.handle_message(at(0.0), &from(1, 2), &hb), None);
        assert_eq!(s.autopilot_id(), None);
        assert_eq!(s.foreign().autopilots, 2);
        let pos = MavMessage::LOCAL_POSITION_NED(Default::default());
        assert_eq!(s.handle_message(at(0.1), &from(2, 1), &pos), None, "its position is not used");
        let px4 = heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, 6 << 16, true);
        assert!(s.handle_message(at(0.2), &autopilot_header(), &px4).is_some());
        assert_eq!((s.autopilot_id(), s.flavour()), (Some((1, 1)), Some(Flavour::Px4)));
        assert_eq!(s.handle_message(at(0.3), &from(2, 1), &hb), None);
        assert_eq!(s.flavour(), Some(Flavour::Px4), "the impostor does not change the flavour");
    }

    fn ack(command: MavCmd, result: MavResult) -> MavMessage {
        MavMessage::COMMAND_ACK(propsonar_dialect::propsonar::COMMAND_ACK_DATA {
            command,
            result,
            target_system: 1,
            target_component: COMPANION_COMPONENT_ID,
            ..Default::default()
        })
    }

    fn mode_requests(msgs: &[MavMessage]) -> Vec<f32> {
        msgs.iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE => {
                    Some(c.param2)
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn release_asks_for_loiter_falls_back_to_brake_and_is_confirmed_by_ack_and_heartbeat() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        let guided = heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 4, true);
        s.handle_message(at(0.0), &autopilot_header(), &guided);
        s.send_setpoint(at(0.0), &hold());
        drain(&mut s);
        s.release(at(10.0));
        assert_eq!(s.handshake(), &Handshake::Released);
        assert_eq!(mode_requests(&drain(&mut s)), vec![5.0], "LOITER first");
        // no answer: resent quickly
        s.handle_timeout(at(10.3));
        assert_eq!(mode_requests(&drain(&mut s)), vec![5.0]);
        // LOITER refused (no position estimate good enough): BRAKE
        s.handle_message(
            at(10.35),
            &autopilot_header(),
            &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_FAILED),
        );
        assert_eq!(mode_requests(&drain(&mut s)), vec![17.0]);
        s.handle_message(
            at(10.4),
            &autopilot_header(),
            &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
        );
        assert!(matches!(s.release_status(), ReleaseStatus::Pending { acked: true, .. }));
        // a HEARTBEAT still in GUIDED does not confirm it; one in BRAKE does
        s.handle_message(at(10.5), &autopilot_header(), &guided);
        assert!(matches!(s.release_status(), ReleaseStatus::Pending { .. }));
        let brake = heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 17, true);
        s.handle_message(at(10.9), &autopilot_header(), &brake);
        let ReleaseStatus::Confirmed { after_s } = s.release_status() else {
            panic!("{:?}", s.release_status())
        };
        assert!((after_s - 0.9).abs() < 1e-9);
        // and no setpoint after the release, however long we poll
        for i in 0..40 {
            s.handle_timeout(at(11.0 + f64::from(i) * 0.05));
        }
        assert!(drain(&mut s)
            .iter()
            .all(|m| !matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_))));
    }

    #[test]
    fn px4_release_stops_the_stream_and_asks_for_auto_loiter() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        let offboard = heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, 6 << 16, true);
        s.handle_message(at(0.0), &autopilot_header(), &offboard);
        s.send_setpoint(at(0.0), &hold());
        s.release(at(0.1));
        let msgs = drain(&mut s);
        assert_eq!(mode_requests(&msgs), vec![4.0]);
        for i in 0..20 {
            s.handle_timeout(at(0.1 + f64::from(i) * 0.05));
        }
        assert!(drain(&mut s)
            .iter()
            .all(|m| !matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_))));
        // every attempt unanswered: failed, reported
        for i in 0..40 {
            s.handle_timeout(at(2.0 + f64::from(i) * 0.25));
        }
        assert_eq!(s.release_status(), ReleaseStatus::Failed);
    }

    #[test]
    fn the_session_asks_the_autopilot_for_position_and_attitude_until_they_arrive() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        s.handle_timeout(at(0.0));
        assert!(drain(&mut s).iter().all(|m| !matches!(m, MavMessage::COMMAND_LONG(_))));
        let hb = heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 5, false);
        s.handle_message(at(0.0), &autopilot_header(), &hb);
        s.handle_timeout(at(0.05));
        let asked: Vec<f32> = drain(&mut s)
            .iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c)
                    if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL =>
                {
                    Some(c.param1)
                }
                _ => None,
            })
            .collect();
        assert_eq!(asked, vec![32.0, 30.0]);
        s.handle_message(
            at(0.2),
            &autopilot_header(),
            &MavMessage::LOCAL_POSITION_NED(Default::default()),
        );
        s.handle_message(at(0.2), &autopilot_header(), &MavMessage::ATTITUDE(Default::default()));
        s.handle_timeout(at(1.5));
        assert!(
            drain(&mut s).iter().all(|m| !matches!(m, MavMessage::COMMAND_LONG(_))),
            "arrived: no more requests"
        );
    }

    #[test]
    fn poll_timeout_is_the_heartbeat_then_a_command_retry() {
        let mut s = AutopilotSession::new(SessionConfig::default());
        assert_eq!(s.poll_timeout(), Some(Instant::ZERO), "our first HEARTBEAT");
        s.handle_timeout(at(0.0));
        assert_eq!(s.poll_timeout(), Some(at(1.0)), "the next HEARTBEAT");
        let guided = heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 5, true);
        s.handle_message(at(0.1), &autopilot_header(), &guided);
        s.engage(at(0.1));
        s.handle_timeout(at(0.1));
        assert!(s.poll_timeout() > Some(at(0.1)), "the stream requests went out");
        let retry = s.poll_timeout().expect("armed");
        let timeout_s = SessionConfig::default().command_timeout_s;
        assert!(retry > at(0.1 + timeout_s) && retry < at(0.11 + timeout_s), "{retry:?}");
        drain(&mut s);
        s.handle_timeout(retry);
        assert_eq!(mode_requests(&drain(&mut s)).len(), 1, "resent at its timeout");
    }
}
