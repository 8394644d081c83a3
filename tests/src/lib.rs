//! Helpers shared by the end-to-end tests: MAVLink frames made with the dialect's encoder, free
//! loopback ports, waits bounded on tokio's (paused) clock. Not a test itself; see `tests/e2e/`.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavCmd, MavModeFlag, MavState, MavType, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA,
    HEARTBEAT_DATA,
};
use propsonar_dialect::MavMessage;
use propsonar_router::InternalLink;
use tokio::time::timeout;

/// Every wait in these tests gives up after this long. The tests run on tokio's paused clock
/// (`start_paused = true`): this is virtual time, which only advances once every task is idle, so
/// a broken test fails after 5 virtual seconds instead of hanging, and no test waits for real.
pub const TIMEOUT: Duration = Duration::from_secs(5);
/// How often [`eventually`] looks at its condition again (virtual time).
pub const POLL_INTERVAL: Duration = Duration::from_millis(10);

/// The next frame the router sends to `link`; panics if none comes within [`TIMEOUT`].
pub async fn next_frame(link: &mut InternalLink) -> Vec<u8> {
    match timeout(TIMEOUT, link.rx.recv()).await {
        Ok(Some(frame)) => frame.to_vec(),
        Ok(None) => panic!("router closed the link"),
        Err(_) => panic!("no frame on the internal link within {TIMEOUT:?}"),
    }
}

/// Panics if the router sends `link` a frame within `wait`.
pub async fn nothing_within(link: &mut InternalLink, wait: Duration) {
    if let Ok(Some(frame)) = timeout(wait, link.rx.recv()).await {
        panic!("unexpected frame {frame:02X?}");
    }
}

/// Waits until `done` (an async check) says true, looking every [`POLL_INTERVAL`]; panics with
/// `what` if it has not within [`TIMEOUT`].
pub async fn eventually<F, Fut>(what: &str, mut done: F)
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let waited = timeout(TIMEOUT, async {
        while !done().await {
            tokio::time::sleep(POLL_INTERVAL).await;
        }
    })
    .await;
    assert!(waited.is_ok(), "{what} within {TIMEOUT:?}");
}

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
