//! The companion's own HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 1 Hz by
//! default): a frame source fed with nothing, and the task that sends it over an internal link.

use std::time::Duration;

use propsonar_dialect::frame::{FrameWriter, MAX_FRAME_LEN};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, MINOR_MAVLINK_VERSION,
};
use propsonar_dialect::MavMessage;
use serde::Deserialize;

use crate::InternalLink;

/// MAV_COMP_ID_ONBOARD_COMPUTER (common.xml): the companion computer's component id.
pub const ONBOARD_COMPUTER_COMPID: u8 = 191;
/// The vehicle's system id in the MAVLink default setup (ArduPilot SYSID_THISMAV, PX4 MAV_SYS_ID).
pub const DEFAULT_SYSID: u8 = 1;
/// Every MAVLink component sends HEARTBEAT at 1 Hz (mavlink.io, "Heartbeat/Connection Protocol").
pub const DEFAULT_RATE_HZ: f64 = 1.0;

/// `[heartbeat]` of the run config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeartbeatConfig {
    pub enabled: bool,
    pub system_id: u8,
    pub component_id: u8,
    pub rate_hz: f64,
}

impl Default for HeartbeatConfig {
    fn default() -> Self {
        HeartbeatConfig {
            enabled: true,
            system_id: DEFAULT_SYSID,
            component_id: ONBOARD_COMPUTER_COMPID,
            rate_hz: DEFAULT_RATE_HZ,
        }
    }
}

impl HeartbeatConfig {
    /// Time between two heartbeats; `None` if the rate is outside
    /// [`crate::config::limits::HEARTBEAT_RATE_HZ`].
    pub fn period(&self) -> Option<Duration> {
        crate::config::heartbeat_period(self.rate_hz).ok()
    }
}

/// Builds consecutive HEARTBEAT frames of one component (sequence numbers counting up).
#[derive(Debug)]
pub struct HeartbeatSource {
    writer: FrameWriter,
}

impl HeartbeatSource {
    pub fn new(system_id: u8, component_id: u8) -> Self {
        HeartbeatSource { writer: FrameWriter::new(system_id, component_id) }
    }

    /// The next HEARTBEAT frame (MAVLink 2).
    pub fn next_frame(&mut self) -> Vec<u8> {
        let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: MINOR_MAVLINK_VERSION,
        });
        let mut buf = [0u8; MAX_FRAME_LEN];
        // A HEARTBEAT (9-byte payload) always fits the 280-byte buffer and an 8-bit system id.
        self.writer.write(&message, &mut buf).map(<[u8]>::to_vec).unwrap_or_default()
    }
}

/// Sends a heartbeat every `period` over `link` until the router stops; frames routed to the
/// heartbeat component are read and discarded.
pub async fn run(mut link: InternalLink, config: HeartbeatConfig, period: Duration) {
    let mut source = HeartbeatSource::new(config.system_id, config.component_id);
    let mut ticks = tokio::time::interval(period);
    // A late tick (a loaded machine) must not be followed by a burst: never faster than the rate.
    ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = ticks.tick() => {
                if link.tx.send(source.next_frame()).await.is_err() {
                    return;
                }
            }
            frame = link.rx.recv() => {
                if frame.is_none() {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavframe::{Frame, MessageTable};

    #[test]
    fn heartbeat_frames_are_onboard_controller_with_counting_sequence() {
        let mut source = HeartbeatSource::new(1, ONBOARD_COMPUTER_COMPID);
        for seq in 0..3u8 {
            let bytes = source.next_frame();
            let frame = Frame::parse(&bytes, MessageTable::propsonar()).expect("valid heartbeat");
            let header = frame.header();
            assert_eq!((header.seq, header.sysid, header.compid, header.msg_id), (seq, 1, 191, 0));
            // Payload: custom_mode u32, type 18 (ONBOARD_CONTROLLER), autopilot 8 (INVALID),
            // base_mode 0, system_status 4 (ACTIVE), mavlink_version 3.
            assert_eq!(
                frame.payload(),
                &[0, 0, 0, 0, 18, 8, 0, 4, 3][..usize::from(header.payload_len)]
            );
        }
    }

    #[test]
    fn period_follows_the_rate() {
        let config = HeartbeatConfig { rate_hz: 4.0, ..HeartbeatConfig::default() };
        assert_eq!(config.period(), Some(Duration::from_millis(250)));
        assert_eq!(HeartbeatConfig { rate_hz: 0.0, ..config }.period(), None);
    }
}
