//! COMMAND_LONG classification: what the sensor accepts, refuses, or ignores as not its own.

use propsonar_dialect::commands::{classify, command_long, CommandRefusal, SensorCommand};
use propsonar_dialect::propsonar::{MavCmd, COMMAND_LONG_DATA};

const SYS: u8 = 1;
const COMP: u8 = 158;

fn cmd(command: MavCmd, target_component: u8, params: [f32; 7]) -> COMMAND_LONG_DATA {
    command_long(command, (SYS, target_component), params, 0)
}

#[test]
fn reboot_addressed_to_the_component() {
    let reboot = MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN;
    assert_eq!(
        classify(&cmd(reboot, COMP, [1.0, 0., 0., 0., 0., 0., 0.]), SYS, COMP),
        Ok(SensorCommand::Reboot)
    );
    assert_eq!(
        classify(&cmd(reboot, COMP, [0., 0., 1.0, 0., 0., 0., 0.]), SYS, COMP),
        Ok(SensorCommand::Reboot)
    );
    assert_eq!(
        classify(&cmd(reboot, 0, [0., 0., 1.0, 158.0, 0., 0., 0.]), SYS, COMP),
        Ok(SensorCommand::Reboot),
        "broadcast naming our compid in param4"
    );
    assert_eq!(
        classify(&cmd(reboot, 0, [1.0, 0., 0., 0., 0., 0., 0.]), SYS, COMP),
        Err(CommandRefusal::NotForUs),
        "a broadcast autopilot reboot is not ours"
    );
    assert_eq!(classify(&cmd(reboot, COMP, [0.; 7]), SYS, COMP), Err(CommandRefusal::BadParams));
    assert_eq!(
        classify(&cmd(reboot, 1, [1.0, 0., 0., 0., 0., 0., 0.]), SYS, COMP),
        Err(CommandRefusal::NotForUs)
    );
}

#[test]
fn free_field_calibration_needs_param3_and_our_compid() {
    let cal = MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION;
    let free_field = [0., 0., 1.0, 0., 0., 0., 0.];
    assert_eq!(
        classify(&cmd(cal, COMP, free_field), SYS, COMP),
        Ok(SensorCommand::CalibrateFreeField)
    );
    assert_eq!(classify(&cmd(cal, 0, free_field), SYS, COMP), Err(CommandRefusal::NotForUs));
    assert_eq!(
        classify(&cmd(cal, COMP, [1.0, 0., 1.0, 0., 0., 0., 0.]), SYS, COMP),
        Err(CommandRefusal::BadParams)
    );
}

#[test]
fn message_intervals_and_requests() {
    let set = MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL;
    assert_eq!(
        classify(&cmd(set, COMP, [53_101.0, 200_000.0, 0., 0., 0., 0., 0.]), SYS, COMP),
        Ok(SensorCommand::SetMessageInterval { msg_id: 53_101, interval_us: 200_000.0 })
    );
    assert_eq!(
        classify(&cmd(set, COMP, [1.5, 0., 0., 0., 0., 0., 0.]), SYS, COMP),
        Err(CommandRefusal::BadParams)
    );
    let req = MavCmd::MAV_CMD_REQUEST_MESSAGE;
    assert_eq!(
        classify(&cmd(req, 0, [132.0, 0., 0., 0., 0., 0., 0.]), SYS, COMP),
        Ok(SensorCommand::RequestMessage { msg_id: 132 })
    );
}

#[test]
fn other_commands_and_other_systems() {
    let takeoff = MavCmd::MAV_CMD_NAV_TAKEOFF;
    assert_eq!(classify(&cmd(takeoff, COMP, [0.; 7]), SYS, COMP), Err(CommandRefusal::Unsupported));
    assert_eq!(classify(&cmd(takeoff, 0, [0.; 7]), SYS, COMP), Err(CommandRefusal::NotForUs));
    let mut other_system =
        cmd(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, COMP, [1.0, 0., 0., 0., 0., 0., 0.]);
    other_system.target_system = 2;
    assert_eq!(classify(&other_system, SYS, COMP), Err(CommandRefusal::NotForUs));
}
