//! A mock autopilot with ArduPilot-like or PX4-like behaviour, sans-IO: MAVLink messages in,
//! MAVLink messages out, physics advanced by the caller's clock.
//!
//! Behaviour copied from the real ones (DESIGN.md): HEARTBEAT at 1 Hz with the flavour's
//! autopilot id and custom_mode encoding; LOCAL_POSITION_NED and ATTITUDE streams; DO_SET_MODE and
//! COMPONENT_ARM_DISARM answered with COMMAND_ACK; SET_POSITION_TARGET_LOCAL_NED accepted in
//! ArduPilot GUIDED in frames 1, 7, 8, 9 (body frames rotated by yaw, offset frames added to the
//! position; velocity targets stop after GUID_TIMEOUT = 3 s) and by PX4 in frames 1 and 8 only
//! (no position in BODY_NED); PX4 enters OFFBOARD only after setpoints streamed above 2 Hz for 1 s
//! and falls back to POSCTL after COM_OF_LOSS_T = 1 s without one. The vehicle is airborne from the
//! start (the paper's vehicle hangs on an arm); disarmed it holds where it is.
//!
//! Streams: like a real autopilot on an extra port, LOCAL_POSITION_NED and ATTITUDE are sent only
//! once asked for (MAV_CMD_SET_MESSAGE_INTERVAL, or ArduPilot's REQUEST_DATA_STREAM), unless the
//! mock is built with [`StreamPolicy::Unsolicited`] (a port whose stream rates were configured).

// REQUEST_DATA_STREAM is deprecated in common.xml; ArduPilot still honours it, so the mock does.
#![allow(deprecated)]

use std::collections::VecDeque;

use propsonar_dialect::propsonar::{
    MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, MavSeverity, MavState, MavType,
    PositionTargetTypemask as Mask, ATTITUDE_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA,
    HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, REQUEST_DATA_STREAM_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use propsonar_dialect::{MavHeader, MessageData};

use super::vehicle::{Guidance, Vehicle};
use propsonar_autopilot::modes::{
    companion_custom_mode, custom_mode_from_params, is_companion_mode, px4_custom_mode,
    px4_main_mode, Flavour, ARDUCOPTER_LOITER, PX4_MAIN_POSCTL,
};
use propsonar_time::{Duration, Instant};

/// ArduPilot GUID_TIMEOUT default (s): a velocity target older than this stops the vehicle.
pub const GUID_TIMEOUT_S: f64 = 3.0;
/// PX4 COM_OF_LOSS_T default (s): OFFBOARD without a setpoint for this long fails over.
pub const COM_OF_LOSS_T_S: f64 = 1.0;
/// PX4 wants setpoints for this long before OFFBOARD (s) ...
pub const OFFBOARD_PRESTREAM_S: f64 = 1.0;
/// ... with no gap longer than this (s), i.e. above 2 Hz.
pub const OFFBOARD_MAX_GAP_S: f64 = 0.5;
/// Physics step (s): the physics clock counts it in `f64` seconds.
pub const PHYSICS_DT_S: f64 = 0.002;
/// The physics step as the vehicle takes it.
const PHYSICS_DT: Duration = Duration::from_millis(2);
/// Stream rates (Hz): HEARTBEAT 1 Hz (MAVLink microservice rule); position and attitude at 20 Hz,
/// what companions usually request (SRn_POSITION / SET_MESSAGE_INTERVAL).
pub const HEARTBEAT_RATE_HZ: f64 = 1.0;
pub const POSITION_RATE_HZ: f64 = 20.0;
pub const ATTITUDE_RATE_HZ: f64 = 20.0;
/// Fastest stream the mock honours (s): ArduPilot caps at its main loop rate (400 Hz).
const MIN_STREAM_INTERVAL_S: f64 = 0.0025;
/// ArduPilot's REQUEST_DATA_STREAM ids for the groups carrying position and attitude.
const DATA_STREAM_ALL: u8 = 0;
const DATA_STREAM_POSITION: u8 = 6;
const DATA_STREAM_EXTRA1: u8 = 10;

/// Whether LOCAL_POSITION_NED and ATTITUDE flow before anyone asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StreamPolicy {
    /// Nothing until asked, like ArduCopter's SERIAL1+ (rates 0) or PX4's extra links.
    #[default]
    OnRequest,
    /// At `POSITION_RATE_HZ` / `ATTITUDE_RATE_HZ` from the start (stream rates configured).
    Unsolicited,
}

/// Why a SET_POSITION_TARGET_LOCAL_NED was not used (counted, for tests and the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SetpointCounters {
    pub applied: u32,
    /// ArduPilot: not in GUIDED.
    pub not_in_companion_mode: u32,
    pub unsupported_frame: u32,
    /// PX4: a position in BODY_NED.
    pub body_position_unsupported: u32,
    pub invalid_mask: u32,
    pub wrong_target: u32,
    /// PX4: stored but not flown because not in OFFBOARD.
    pub stored_only: u32,
}

/// The mock autopilot.
#[derive(Debug)]
pub struct MockAutopilot {
    flavour: Flavour,
    system_id: u8,
    component_id: u8,
    vehicle: Vehicle,
    custom_mode: u32,
    armed: bool,
    physics_s: f64,
    setpoint_times: VecDeque<f64>,
    last_velocity_target_s: Option<f64>,
    offboard_setpoint: Option<Guidance>,
    outbox: VecDeque<MavMessage>,
    next_heartbeat_s: f64,
    next_position_s: f64,
    next_attitude_s: f64,
    position_interval_s: Option<f64>,
    attitude_interval_s: Option<f64>,
    counters: SetpointCounters,
    mode_changes: Vec<(f64, u32)>,
}

fn hold_mode(flavour: Flavour) -> u32 {
    match flavour {
        Flavour::ArduPilot => ARDUCOPTER_LOITER,
        Flavour::Px4 => px4_custom_mode(PX4_MAIN_POSCTL, 0),
    }
}

impl MockAutopilot {
    /// A mock autopilot of `flavour` with system id `system_id` flying `vehicle`, disarmed, in
    /// its position-hold mode (LOITER / POSCTL).
    pub fn new(flavour: Flavour, system_id: u8, vehicle: Vehicle) -> Self {
        MockAutopilot {
            flavour,
            system_id,
            component_id: 1,
            vehicle,
            custom_mode: hold_mode(flavour),
            armed: false,
            physics_s: 0.0,
            setpoint_times: VecDeque::new(),
            last_velocity_target_s: None,
            offboard_setpoint: None,
            outbox: VecDeque::new(),
            next_heartbeat_s: 0.0,
            next_position_s: 0.0,
            next_attitude_s: 0.0,
            position_interval_s: None,
            attitude_interval_s: None,
            counters: SetpointCounters::default(),
            mode_changes: Vec::new(),
        }
    }

    /// The same mock with another stream policy.
    pub fn with_streams(mut self, policy: StreamPolicy) -> Self {
        let (p, a) = match policy {
            StreamPolicy::OnRequest => (None, None),
            StreamPolicy::Unsolicited => {
                (Some(1.0 / POSITION_RATE_HZ), Some(1.0 / ATTITUDE_RATE_HZ))
            }
        };
        self.position_interval_s = p;
        self.attitude_interval_s = a;
        self
    }

    /// Current (LOCAL_POSITION_NED, ATTITUDE) intervals (s); `None` = not streamed.
    pub fn stream_intervals_s(&self) -> (Option<f64>, Option<f64>) {
        (self.position_interval_s, self.attitude_interval_s)
    }

    pub fn flavour(&self) -> Flavour {
        self.flavour
    }

    pub fn header(&self, sequence: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence,
        }
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The vehicle, for fault injection (gusts).
    pub fn vehicle_mut(&mut self) -> &mut Vehicle {
        &mut self.vehicle
    }

    pub fn armed(&self) -> bool {
        self.armed
    }

    pub fn custom_mode(&self) -> u32 {
        self.custom_mode
    }

    pub fn in_companion_mode(&self) -> bool {
        is_companion_mode(self.flavour, self.custom_mode)
    }

    pub fn counters(&self) -> SetpointCounters {
        self.counters
    }

    /// Every mode change so far: (time, custom_mode).
    pub fn mode_changes(&self) -> &[(f64, u32)] {
        &self.mode_changes
    }

    /// The pilot (RC) switches to the position-hold mode.
    pub fn pilot_takes_over(&mut self, now: Instant) {
        self.set_mode(now.as_secs_f64(), hold_mode(self.flavour));
        self.text(MavSeverity::MAV_SEVERITY_INFO, "pilot: mode change");
    }

    /// Next message to send.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// When the mock next has something to send or decide: its HEARTBEAT, a stream it was asked
    /// for, or a failsafe (GUID_TIMEOUT, COM_OF_LOSS_T) that physics would trip. Physics itself
    /// needs no call: [`Self::advance`] catches up to any `now`.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let at = Instant::at_or_after_secs_f64;
        let streams = [
            self.position_interval_s.map(|_| self.next_position_s),
            self.attitude_interval_s.map(|_| self.next_attitude_s),
        ];
        // a failsafe trips at the first physics step strictly past its deadline
        let failsafe_s = match self.flavour {
            Flavour::ArduPilot => self
                .last_velocity_target_s
                .filter(|_| matches!(self.vehicle.guidance(), Guidance::Velocity { .. }))
                .map(|since| since + GUID_TIMEOUT_S),
            Flavour::Px4 => self
                .in_companion_mode()
                .then(|| self.setpoint_times.back().copied())
                .flatten()
                .map(|last| last + COM_OF_LOSS_T_S),
        };
        let failsafe = failsafe_s.map(|t| at(t + PHYSICS_DT_S) + PHYSICS_DT);
        streams
            .into_iter()
            .flatten()
            .map(at)
            .chain(failsafe)
            .fold(at(self.next_heartbeat_s), Instant::min)
            .into()
    }

    /// Physics, streams and failsafes due at `now` ([`Self::advance`]).
    pub fn handle_timeout(&mut self, now: Instant) {
        self.advance(now);
    }

    /// Advances physics and streams to `now`.
    pub fn advance(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        while self.physics_s + PHYSICS_DT_S <= now_s {
            self.physics_s += PHYSICS_DT_S;
            let t = self.physics_s;
            self.failsafes(t);
            self.vehicle.step(PHYSICS_DT);
        }
        if now_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = now_s + 1.0 / HEARTBEAT_RATE_HZ;
            self.outbox.push_back(self.heartbeat());
        }
        let time_boot_ms = (now_s * 1000.0) as u32;
        if let Some(interval_s) = self.position_interval_s.filter(|_| now_s >= self.next_position_s)
        {
            self.next_position_s = now_s + interval_s;
            let (p, v) = self.vehicle.reported_position();
            self.outbox.push_back(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms,
                x: p[0] as f32,
                y: p[1] as f32,
                z: p[2] as f32,
                vx: v[0] as f32,
                vy: v[1] as f32,
                vz: v[2] as f32,
            }));
        }
        if let Some(interval_s) = self.attitude_interval_s.filter(|_| now_s >= self.next_attitude_s)
        {
            self.next_attitude_s = now_s + interval_s;
            self.outbox.push_back(MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms,
                roll: 0.0,
                pitch: 0.0,
                yaw: self.vehicle.yaw_rad() as f32,
                rollspeed: 0.0,
                pitchspeed: 0.0,
                yawspeed: 0.0,
            }));
        }
    }

    fn failsafes(&mut self, t: f64) {
        match self.flavour {
            Flavour::ArduPilot => {
                if let (Some(since), Guidance::Velocity { .. }) =
                    (self.last_velocity_target_s, self.vehicle.guidance())
                {
                    if t - since > GUID_TIMEOUT_S {
                        self.vehicle
                            .set_guidance(Guidance::Velocity { velocity_ned_m_s: [0.0; 3] });
                        self.last_velocity_target_s = None;
                        self.text(MavSeverity::MAV_SEVERITY_WARNING, "GUID_TIMEOUT: stopping");
                    }
                }
            }
            Flavour::Px4 => {
                if self.in_companion_mode() {
                    let last = self.setpoint_times.back().copied().unwrap_or(f64::NEG_INFINITY);
                    if t - last > COM_OF_LOSS_T_S {
                        self.set_mode(t, hold_mode(self.flavour));
                        self.text(
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            "Failsafe: offboard lost, POSCTL",
                        );
                    }
                }
            }
        }
    }

    fn set_mode(&mut self, now_s: f64, custom_mode: u32) {
        if custom_mode != self.custom_mode {
            self.custom_mode = custom_mode;
            self.mode_changes.push((now_s, custom_mode));
            self.vehicle.hold_here();
            self.last_velocity_target_s = None;
            if self.flavour == Flavour::Px4 && self.in_companion_mode() {
                if let Some(g) = self.offboard_setpoint {
                    self.vehicle.set_guidance(g);
                }
            }
        }
    }

    fn heartbeat(&self) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        if self.armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        if self.in_companion_mode() {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: self.flavour.autopilot(),
            base_mode,
            system_status: if self.armed {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    fn text(&mut self, severity: MavSeverity, text: &str) {
        tracing::info!(flavour = %self.flavour, "mock autopilot: {text}");
        let mut bytes = [0u8; 50];
        for (b, c) in bytes.iter_mut().zip(text.bytes()) {
            *b = c;
        }
        let data = STATUSTEXT_DATA { severity, text: bytes.into(), ..Default::default() };
        self.outbox.push_back(MavMessage::STATUSTEXT(data));
    }

    fn targets_us(&self, target_system: u8) -> bool {
        target_system == 0 || target_system == self.system_id
    }

    /// A message from a peer.
    pub fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        let now_s = now.as_secs_f64();
        self.advance(now);
        match message {
            MavMessage::COMMAND_LONG(cmd) => self.handle_command(now_s, header, cmd),
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => self.handle_setpoint(now_s, sp),
            MavMessage::REQUEST_DATA_STREAM(r) => self.handle_data_stream_request(r),
            _ => {}
        }
    }

    /// ArduPilot's legacy stream request (PX4 ignores it).
    fn handle_data_stream_request(&mut self, r: &REQUEST_DATA_STREAM_DATA) {
        if self.flavour != Flavour::ArduPilot || !self.targets_us(r.target_system) {
            return;
        }
        let interval = (r.start_stop != 0 && r.req_message_rate > 0)
            .then(|| (1.0 / f64::from(r.req_message_rate)).max(MIN_STREAM_INTERVAL_S));
        let id = r.req_stream_id as u8;
        if id == DATA_STREAM_POSITION || id == DATA_STREAM_ALL {
            self.position_interval_s = interval;
        }
        if id == DATA_STREAM_EXTRA1 || id == DATA_STREAM_ALL {
            self.attitude_interval_s = interval;
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval (us; -1 off, 0 default).
    fn set_message_interval(&mut self, cmd: &COMMAND_LONG_DATA) -> MavResult {
        let (id, interval_us) = (cmd.param1, cmd.param2);
        let interval_s = if interval_us == -1.0 {
            None
        } else if interval_us == 0.0 {
            Some(1.0 / POSITION_RATE_HZ)
        } else if interval_us.is_finite() && interval_us > 0.0 {
            Some((f64::from(interval_us) * 1e-6).max(MIN_STREAM_INTERVAL_S))
        } else {
            return MavResult::MAV_RESULT_DENIED;
        };
        if id == LOCAL_POSITION_NED_DATA::ID as f32 {
            self.position_interval_s = interval_s;
        } else if id == ATTITUDE_DATA::ID as f32 {
            self.attitude_interval_s = interval_s;
        } else {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn ack(&mut self, header: &MavHeader, command: MavCmd, result: MavResult) {
        self.outbox.push_back(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: u8::try_from(header.system_id).unwrap_or(0),
            target_component: header.component_id,
        }));
    }

    fn offboard_stream_ready(&self, now_s: f64) -> bool {
        let recent: Vec<f64> = self
            .setpoint_times
            .iter()
            .copied()
            .filter(|&t| t >= now_s - OFFBOARD_PRESTREAM_S - OFFBOARD_MAX_GAP_S)
            .collect();
        let Some(&first) = recent.first() else { return false };
        let last = recent.last().copied().unwrap_or(first);
        let gaps_ok = recent.windows(2).all(|w| w[1] - w[0] <= OFFBOARD_MAX_GAP_S);
        gaps_ok && now_s - last <= OFFBOARD_MAX_GAP_S && last - first >= OFFBOARD_PRESTREAM_S * 0.95
    }

    fn handle_command(&mut self, now_s: f64, header: &MavHeader, cmd: &COMMAND_LONG_DATA) {
        if !self.targets_us(cmd.target_system) {
            return;
        }
        let result = match cmd.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let arm = cmd.param1 > 0.5;
                if arm != self.armed {
                    self.armed = arm;
                    self.vehicle.hold_here();
                    self.text(
                        MavSeverity::MAV_SEVERITY_INFO,
                        if arm { "Armed" } else { "Disarmed" },
                    );
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
                let base = cmd.param1;
                if !base.is_finite() || (base as u32) & u32::from(custom) == 0 {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else {
                    match custom_mode_from_params(self.flavour, cmd.param2, cmd.param3) {
                        None => MavResult::MAV_RESULT_DENIED,
                        Some(mode)
                            if mode == companion_custom_mode(self.flavour)
                                && self.flavour == Flavour::Px4
                                && !self.offboard_stream_ready(now_s) =>
                        {
                            self.text(
                                MavSeverity::MAV_SEVERITY_WARNING,
                                "OFFBOARD denied: no setpoint stream",
                            );
                            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                        }
                        Some(mode) if self.known_mode(mode) => {
                            self.set_mode(now_s, mode);
                            MavResult::MAV_RESULT_ACCEPTED
                        }
                        Some(_) => MavResult::MAV_RESULT_FAILED,
                    }
                }
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(cmd),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        self.ack(header, cmd.command, result);
    }

    fn known_mode(&self, mode: u32) -> bool {
        match self.flavour {
            // STABILIZE, ALT_HOLD, GUIDED, LOITER, RTL, LAND, POSHOLD, BRAKE
            Flavour::ArduPilot => matches!(mode, 0 | 2 | 4 | 5 | 6 | 9 | 16 | 17),
            // MANUAL .. STABILIZED main modes
            Flavour::Px4 => (1..=7).contains(&px4_main_mode(mode)),
        }
    }

    // BODY_NED / BODY_OFFSET_NED are deprecated in common.xml but ArduPilot and PX4 still take them.
    #[allow(deprecated)]
    fn handle_setpoint(&mut self, now_s: f64, sp: &SET_POSITION_TARGET_LOCAL_NED_DATA) {
        if !self.targets_us(sp.target_system) {
            self.counters.wrong_target += 1;
            return;
        }
        let mask = sp.type_mask;
        let pos_ignore = mask.intersects(
            Mask::POSITION_TARGET_TYPEMASK_X_IGNORE
                | Mask::POSITION_TARGET_TYPEMASK_Y_IGNORE
                | Mask::POSITION_TARGET_TYPEMASK_Z_IGNORE,
        );
        let vel_ignore = mask.intersects(
            Mask::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | Mask::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | Mask::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
        );
        let yaw = self.vehicle.yaw_rad();
        let rotate = |v: [f64; 3]| {
            let (s, c) = yaw.sin_cos();
            [v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2]]
        };
        let pos = [f64::from(sp.x), f64::from(sp.y), f64::from(sp.z)];
        let vel = [f64::from(sp.vx), f64::from(sp.vy), f64::from(sp.vz)];
        let here = self.vehicle.estimated_position_ned_m();
        let frame = sp.coordinate_frame;
        let guidance = match self.flavour {
            Flavour::ArduPilot => {
                if !self.in_companion_mode() {
                    self.counters.not_in_companion_mode += 1;
                    return;
                }
                let body = matches!(
                    frame,
                    MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED
                );
                let offset = body || frame == MavFrame::MAV_FRAME_LOCAL_OFFSET_NED;
                if !(offset || frame == MavFrame::MAV_FRAME_LOCAL_NED) {
                    self.counters.unsupported_frame += 1;
                    return;
                }
                if !pos_ignore {
                    let mut p = if body { rotate(pos) } else { pos };
                    if offset {
                        for i in 0..3 {
                            p[i] += here[i];
                        }
                    }
                    Guidance::Position { target_ned_m: p }
                } else if !vel_ignore {
                    self.last_velocity_target_s = Some(now_s);
                    Guidance::Velocity { velocity_ned_m_s: if body { rotate(vel) } else { vel } }
                } else {
                    // ArduPilot: "input is not valid so stop"
                    self.counters.invalid_mask += 1;
                    self.vehicle.hold_here();
                    return;
                }
            }
            Flavour::Px4 => {
                let guidance = match frame {
                    MavFrame::MAV_FRAME_LOCAL_NED if !pos_ignore => {
                        Guidance::Position { target_ned_m: pos }
                    }
                    MavFrame::MAV_FRAME_LOCAL_NED if !vel_ignore => {
                        Guidance::Velocity { velocity_ned_m_s: vel }
                    }
                    MavFrame::MAV_FRAME_BODY_NED if !vel_ignore => {
                        Guidance::Velocity { velocity_ned_m_s: rotate(vel) }
                    }
                    MavFrame::MAV_FRAME_BODY_NED if !pos_ignore => {
                        self.counters.body_position_unsupported += 1;
                        return;
                    }
                    MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_BODY_NED => {
                        self.counters.invalid_mask += 1;
                        return;
                    }
                    _ => {
                        self.counters.unsupported_frame += 1;
                        return;
                    }
                };
                self.setpoint_times.push_back(now_s);
                while self.setpoint_times.front().is_some_and(|&t| t < now_s - 5.0) {
                    self.setpoint_times.pop_front();
                }
                self.offboard_setpoint = Some(guidance);
                if !self.in_companion_mode() {
                    self.counters.stored_only += 1;
                    return;
                }
                guidance
            }
        };
        if !self.armed {
            self.counters.not_in_companion_mode += 1;
            return;
        }
        self.counters.applied += 1;
        self.vehicle.set_guidance(guidance);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleParams;

    fn mock(flavour: Flavour) -> MockAutopilot {
        let params = VehicleParams {
            turbulence_accel_m_s2: 0.0,
            ekf_drift_m_sqrt_s: 0.0,
            ekf_noise_m: 0.0,
            push_accel_m_s2: 0.0,
            ..Default::default()
        };
        MockAutopilot::new(flavour, 1, Vehicle::new(params, [0.0, 0.0, -1.0], 0.0, 3))
    }

    fn gcs() -> MavHeader {
        MavHeader { system_id: 255, component_id: 190, sequence: 0 }
    }

    fn command(ap: &mut MockAutopilot, now: f64, command: MavCmd, p: [f32; 3]) -> MavResult {
        let cmd = COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            command,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        };
        ap.handle_message(Instant::from_secs_f64(now), &gcs(), &MavMessage::COMMAND_LONG(cmd));
        let mut result = None;
        while let Some(m) = ap.poll_transmit() {
            if let MavMessage::COMMAND_ACK(ack) = m {
                result = Some(ack.result);
            }
        }
        result.expect("every command is acknowledged")
    }

    fn setpoint(ap: &mut MockAutopilot, now: f64, frame: MavFrame, mask: u16, xyz: [f32; 3]) {
        let sp = SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: xyz[0],
            y: xyz[1],
            z: xyz[2],
            vx: xyz[0],
            type_mask: Mask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
            ..Default::default()
        };
        ap.handle_message(
            Instant::from_secs_f64(now),
            &gcs(),
            &MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp),
        );
    }

    /// Position only, yaw ignored (common.xml POSITION_TARGET_TYPEMASK bits 3-8, 10, 11).
    const POSITION_ONLY: u16 = 3576;
    /// Velocity only, yaw ignored.
    const VELOCITY_ONLY: u16 = 3527;
    const MODE_CUSTOM: f32 = 1.0;

    #[test]
    #[allow(deprecated)]
    fn ardupilot_takes_setpoints_only_in_guided_and_only_in_frames_1_7_8_9() {
        let mut ap = mock(Flavour::ArduPilot);
        assert_eq!(
            command(&mut ap, 0.0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        setpoint(&mut ap, 0.1, MavFrame::MAV_FRAME_BODY_OFFSET_NED, POSITION_ONLY, [0.5, 0.0, 0.0]);
        assert_eq!(ap.counters().not_in_companion_mode, 1);
        assert_eq!(
            command(&mut ap, 0.2, MavCmd::MAV_CMD_DO_SET_MODE, [MODE_CUSTOM, 4.0, 0.0]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert!(ap.in_companion_mode());
        setpoint(&mut ap, 0.3, MavFrame::MAV_FRAME_GLOBAL, POSITION_ONLY, [0.5, 0.0, 0.0]);
        assert_eq!(ap.counters().unsupported_frame, 1);
        for frame in [
            MavFrame::MAV_FRAME_LOCAL_NED,
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_NED,
            MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        ] {
            setpoint(&mut ap, 0.4, frame, POSITION_ONLY, [0.5, 0.0, 0.0]);
        }
        assert_eq!(ap.counters().applied, 4);
        // BODY_OFFSET_NED is an offset from the current position: 0.5 m ahead.
        ap.advance(Instant::from_secs_f64(20.0));
        assert!((ap.vehicle().position_ned_m()[0] - 0.5).abs() < 0.01);
    }

    #[test]
    #[allow(deprecated)]
    fn ardupilot_velocity_targets_stop_after_guid_timeout() {
        let mut ap = mock(Flavour::ArduPilot);
        command(&mut ap, 0.0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]);
        command(&mut ap, 0.0, MavCmd::MAV_CMD_DO_SET_MODE, [MODE_CUSTOM, 4.0, 0.0]);
        setpoint(&mut ap, 0.0, MavFrame::MAV_FRAME_BODY_NED, VELOCITY_ONLY, [0.2, 0.0, 0.0]);
        ap.advance(Instant::from_secs_f64(2.5));
        assert!(ap.vehicle().velocity_ned_m_s()[0] > 0.15, "flying at the commanded velocity");
        ap.advance(Instant::from_secs_f64(5.0));
        assert!(ap.vehicle().velocity_ned_m_s()[0].abs() < 0.01, "stopped after GUID_TIMEOUT");
    }

    #[test]
    #[allow(deprecated)]
    fn px4_needs_a_setpoint_stream_before_offboard_and_fails_over_when_it_stops() {
        let mut ap = mock(Flavour::Px4);
        command(&mut ap, 0.0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]);
        let offboard = [MODE_CUSTOM, 6.0, 0.0];
        assert_eq!(
            command(&mut ap, 0.1, MavCmd::MAV_CMD_DO_SET_MODE, offboard),
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        );
        // BODY_NED positions are not supported by PX4
        setpoint(&mut ap, 0.2, MavFrame::MAV_FRAME_BODY_NED, POSITION_ONLY, [0.5, 0.0, 0.0]);
        assert_eq!(ap.counters().body_position_unsupported, 1);
        setpoint(&mut ap, 0.2, MavFrame::MAV_FRAME_BODY_OFFSET_NED, POSITION_ONLY, [0.5, 0.0, 0.0]);
        assert_eq!(ap.counters().unsupported_frame, 1);
        let mut t = 0.2;
        while t < 0.8 {
            setpoint(&mut ap, t, MavFrame::MAV_FRAME_LOCAL_NED, POSITION_ONLY, [0.3, 0.0, -1.0]);
            t += 0.1;
        }
        assert_eq!(
            command(&mut ap, t, MavCmd::MAV_CMD_DO_SET_MODE, offboard),
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            "0.6 s of stream is not enough"
        );
        while t < 1.5 {
            setpoint(&mut ap, t, MavFrame::MAV_FRAME_LOCAL_NED, POSITION_ONLY, [0.3, 0.0, -1.0]);
            t += 0.1;
        }
        assert_eq!(
            command(&mut ap, t, MavCmd::MAV_CMD_DO_SET_MODE, offboard),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert!(ap.in_companion_mode());
        // stop streaming: COM_OF_LOSS_T later PX4 is in POSCTL
        ap.advance(Instant::from_secs_f64(t + COM_OF_LOSS_T_S + 0.1));
        assert!(!ap.in_companion_mode());
        assert_eq!(px4_main_mode(ap.custom_mode()), PX4_MAIN_POSCTL);
    }
}
