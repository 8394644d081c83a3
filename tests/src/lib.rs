//! Helpers shared by the end-to-end tests: MAVLink frames made with the dialect's encoder, free
//! loopback ports, bounded waits. Not a test itself; the tests live in `tests/e2e/`.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavCmd, MavModeFlag, MavState, MavType, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA,
    HEARTBEAT_DATA,
};
use propsonar_dialect::MavMessage;

/// Every wait in these tests gives up after this long.
pub const TIMEOUT: Duration = Duration::from_secs(5);

/// One MAVLink 2 frame of `message` from `sysid/compid`.
pub fn frame(seq: u8, (sysid, compid): (u8, u8), message: &MavMessage) -> Vec<u8> {
    let header = MavHeader { system_id: u32::from(sysid), component_id: compid, sequence: seq };
    let mut buf = [0u8; MAX_FRAME_LEN];
    match encode(MavlinkVersion::V2, header, message, &mut buf) {
        Ok(len) => buf[..len].to_vec(),
        Err(e) => panic!("test frame does not encode: {e}"),
    }
}

/// A HEARTBEAT of a generic component.
pub fn heartbeat(seq: u8, ids: (u8, u8)) -> Vec<u8> {
    let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GENERIC,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    frame(seq, ids, &message)
}

/// A DISTANCE_SENSOR whose current_distance carries a tag.
pub fn distance(seq: u8, ids: (u8, u8), distance_cm: u16) -> Vec<u8> {
    let message = MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
        min_distance: 20,
        max_distance: 400,
        current_distance: distance_cm,
        covariance: 255,
        ..DISTANCE_SENSOR_DATA::default()
    });
    frame(seq, ids, &message)
}

/// A COMMAND_LONG to `target` whose param1 carries a tag.
pub fn command(seq: u8, ids: (u8, u8), target: (u8, u8), tag: f32) -> Vec<u8> {
    let message = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: target.0,
        target_component: target.1,
        command: MavCmd::MAV_CMD_USER_1,
        param1: tag,
        ..COMMAND_LONG_DATA::default()
    });
    frame(seq, ids, &message)
}

/// A 127.0.0.1 port that was free a moment ago.
pub fn free_udp_port() -> u16 {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind an ephemeral loopback port");
    socket.local_addr().expect("bound socket has an address").port()
}

/// `127.0.0.1:port`.
pub fn loopback(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}
