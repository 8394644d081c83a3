//! Who may change the sensor: PARAM_SET, reboot and calibrate only from the vehicle's own system
//! (PSN_SYSID: autopilot, companion) and PSN_CMD_SYSID (default 255, the ground station); anyone
//! else is ignored (PARAM_SET) or DENIED (commands) and counted.

use propsonar_dialect::propsonar::{MavCmd, MavMessage, MavParamType, MavResult};
use propsonar_firmware::Port;

use crate::only;
use crate::support::{param_set, sensor_command, Bench};

/// Another vehicle's companion, or anyone on a shared radio.
const STRANGER: (u8, u8) = (42, 191);
/// Our vehicle's autopilot.
const AUTOPILOT: (u8, u8) = (1, 1);

fn set(name: &str, value: f32) -> MavMessage {
    param_set(name, value, MavParamType::MAV_PARAM_TYPE_INT32)
}

fn command(cmd: MavCmd, param3: f32) -> MavMessage {
    sensor_command(cmd, param3)
}

fn param_values(b: &mut Bench) -> Vec<(String, f32)> {
    only!(b.take(Port::Telem), PARAM_VALUE)
        .into_iter()
        .map(|(_, p)| (p.param_id.to_str().unwrap_or("?").to_string(), p.param_value))
        .collect()
}

fn ack_results(b: &mut Bench) -> Vec<(MavCmd, MavResult)> {
    only!(b.take(Port::Telem), COMMAND_ACK)
        .into_iter()
        .map(|(_, a)| (a.command, a.result))
        .collect()
}

#[test]
fn param_set_from_a_stranger_is_ignored_and_from_the_vehicle_or_gcs_applied() {
    let mut b = Bench::new();
    b.send_from(Port::Telem, STRANGER, &set("PSN_SENSOR_ID", 4.0));
    assert!(param_values(&mut b).is_empty(), "no echo, nothing changed");
    assert_eq!(b.app.refused_senders(), 1);
    b.send_from(Port::Telem, AUTOPILOT, &set("PSN_SENSOR_ID", 5.0));
    assert_eq!(param_values(&mut b), vec![("PSN_SENSOR_ID".to_string(), 5.0)]);
    b.send(Port::Telem, &set("PSN_SENSOR_ID", 6.0)); // the GCS, sysid 255
    assert_eq!(param_values(&mut b), vec![("PSN_SENSOR_ID".to_string(), 6.0)]);
}

#[test]
fn reboot_and_calibrate_from_a_stranger_are_denied() {
    let mut b = Bench::new();
    b.send_from(Port::Telem, STRANGER, &command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0.0));
    b.send_from(Port::Telem, STRANGER, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, 1.0));
    assert_eq!(
        ack_results(&mut b),
        vec![
            (MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, MavResult::MAV_RESULT_DENIED),
            (MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, MavResult::MAV_RESULT_DENIED),
        ]
    );
    assert!(!b.app.take_reboot_request(), "no reboot");
    b.send_from(Port::Telem, AUTOPILOT, &command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0.0));
    assert_eq!(
        ack_results(&mut b),
        vec![(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, MavResult::MAV_RESULT_ACCEPTED)]
    );
    assert!(b.app.take_reboot_request());
}

#[test]
fn the_extra_sysid_is_a_parameter_and_0_leaves_only_the_vehicle() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_CMD_SYSID", 0.0));
    assert_eq!(param_values(&mut b), vec![("PSN_CMD_SYSID".to_string(), 0.0)]);
    // the ground station itself is now a stranger
    b.send(Port::Telem, &set("PSN_SENSOR_ID", 7.0));
    assert!(param_values(&mut b).is_empty());
    b.send_from(Port::Telem, AUTOPILOT, &set("PSN_CMD_SYSID", 42.0));
    param_values(&mut b);
    b.send_from(Port::Telem, STRANGER, &set("PSN_SENSOR_ID", 8.0));
    assert_eq!(param_values(&mut b), vec![("PSN_SENSOR_ID".to_string(), 8.0)]);
}
