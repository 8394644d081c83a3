//! The COMMAND_LONG commands the sensor accepts (all standard common.xml commands; no custom
//! ones), how their params are read, and a classifier the firmware and the companion share.
//! Every accepted or refused command is answered with COMMAND_ACK.
//!
//! | command | params | effect | ACK |
//! |---|---|---|---|
//! | MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246) | param3 = 1 with param4 = our compid or 0, or param1 = 1 when addressed to our compid | reboot the sensor (parameters survive) | ACCEPTED, then reboot |
//! | MAV_CMD_PREFLIGHT_CALIBRATION (241) | param3 ("ground pressure", the zero-reference slot) = 1, all others 0, addressed to our compid | free-field calibration: record the array's own response with no wall in range | IN_PROGRESS (progress %), then ACCEPTED or FAILED; state in PSN_CAL_STATE |
//! | MAV_CMD_SET_MESSAGE_INTERVAL (511) | param1 = DISTANCE_SENSOR (132), PROPSONAR_STATUS or PROPSONAR_DELAY_SERIES; param2 = interval us (0 = default, -1 = off) | sets PSN_RATE_HZ / PSN_STAT_RATE / PSN_DS_RATE | ACCEPTED or DENIED |
//! | MAV_CMD_REQUEST_MESSAGE (512) | param1 = a message id the sensor sends (HEARTBEAT, DISTANCE_SENSOR, PROPSONAR_STATUS, AUTOPILOT_VERSION) | sends it once | ACCEPTED or DENIED |
//!
//! Calibration is only accepted when the command names the sensor's component id (a broadcast
//! PREFLIGHT_CALIBRATION is meant for the autopilot's barometer); it needs the propellers turning
//! and no wall within PSN_MAX_DIST.

use crate::propsonar::{MavCmd, COMMAND_LONG_DATA};

/// REBOOT_SHUTDOWN_ACTION value "reboot" (common.xml).
const REBOOT_ACTION: f32 = 1.0;
/// PREFLIGHT_CALIBRATION param3 value that starts the free-field calibration.
pub const CALIBRATION_FREE_FIELD: f32 = 1.0;
/// SET_MESSAGE_INTERVAL param2: restore the default rate.
pub const INTERVAL_DEFAULT: f32 = 0.0;
/// SET_MESSAGE_INTERVAL param2: stop sending the message.
pub const INTERVAL_DISABLE: f32 = -1.0;

/// A COMMAND_LONG to `target` (sysid, compid) with `params` as param1..=param7: the one place
/// the seven params are spelled out (the companion's autopilot session and the tests use it).
pub fn command_long(
    command: MavCmd,
    target: (u8, u8),
    params: [f32; 7],
    confirmation: u8,
) -> COMMAND_LONG_DATA {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system: target.0,
        target_component: target.1,
        confirmation,
    }
}

/// What a COMMAND_LONG asks the sensor to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorCommand {
    /// MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN for this component.
    Reboot,
    /// MAV_CMD_PREFLIGHT_CALIBRATION with param3 = 1: free-field calibration.
    CalibrateFreeField,
    /// MAV_CMD_SET_MESSAGE_INTERVAL: message id and interval (us; 0 default, negative off).
    SetMessageInterval {
        /// Message whose rate changes.
        msg_id: u32,
        /// Interval in microseconds (0 = default, -1 = disable).
        interval_us: f32,
    },
    /// MAV_CMD_REQUEST_MESSAGE: send this message once.
    RequestMessage {
        /// Requested message id.
        msg_id: u32,
    },
}

/// Why a COMMAND_LONG is not for the sensor or not acceptable (the firmware maps these to
/// COMMAND_ACK results, or stays silent when the command is not addressed to it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandRefusal {
    /// target_system / target_component name someone else: no ACK.
    NotForUs,
    /// Addressed to us but a command we do not implement: MAV_RESULT_UNSUPPORTED.
    Unsupported,
    /// Known command with params we do not accept: MAV_RESULT_DENIED.
    BadParams,
}

/// Classifies a COMMAND_LONG for a sensor with ids (`system_id`, `component_id`).
/// target_system 0 and target_component 0 are broadcasts.
pub fn classify(
    cmd: &COMMAND_LONG_DATA,
    system_id: u8,
    component_id: u8,
) -> Result<SensorCommand, CommandRefusal> {
    let system_ok = cmd.target_system == 0 || cmd.target_system == system_id;
    let to_us = cmd.target_component == component_id;
    let broadcast = cmd.target_component == 0;
    if !system_ok || !(to_us || broadcast) {
        return Err(CommandRefusal::NotForUs);
    }
    match cmd.command {
        MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN => {
            let component_reboot = cmd.param3 == REBOOT_ACTION
                && (cmd.param4 == 0.0 || cmd.param4 == f32::from(component_id));
            // param1 is "autopilot": only honour it when the command names us explicitly.
            let direct_reboot = to_us && cmd.param1 == REBOOT_ACTION;
            if component_reboot || direct_reboot {
                Ok(SensorCommand::Reboot)
            } else if to_us {
                Err(CommandRefusal::BadParams)
            } else {
                Err(CommandRefusal::NotForUs)
            }
        }
        MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION => {
            if !to_us {
                return Err(CommandRefusal::NotForUs);
            }
            let others_zero =
                [cmd.param1, cmd.param2, cmd.param4, cmd.param5, cmd.param6, cmd.param7]
                    .iter()
                    .all(|&p| p == 0.0);
            if cmd.param3 == CALIBRATION_FREE_FIELD && others_zero {
                Ok(SensorCommand::CalibrateFreeField)
            } else {
                Err(CommandRefusal::BadParams)
            }
        }
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => message_id_param(cmd.param1)
            .map(|msg_id| SensorCommand::SetMessageInterval { msg_id, interval_us: cmd.param2 })
            .ok_or(CommandRefusal::BadParams),
        MavCmd::MAV_CMD_REQUEST_MESSAGE => message_id_param(cmd.param1)
            .map(|msg_id| SensorCommand::RequestMessage { msg_id })
            .ok_or(CommandRefusal::BadParams),
        _ if to_us => Err(CommandRefusal::Unsupported),
        _ => Err(CommandRefusal::NotForUs),
    }
}

/// A message id carried in a float param (whole number, 0..2^24).
fn message_id_param(param: f32) -> Option<u32> {
    /// MAVLink 2 message ids are 24 bits.
    const MAX_MSG_ID: f32 = 16_777_215.0;
    if param.is_finite() && (0.0..=MAX_MSG_ID).contains(&param) && param == (param as u32) as f32 {
        Some(param as u32)
    } else {
        None
    }
}
