//! The sensor's 1 Hz HEARTBEAT: a component that is not an autopilot (MAV_AUTOPILOT_INVALID, so
//! ground stations do not take it for a vehicle) and has no MAV_TYPE of its own (GENERIC).

use crate::propsonar::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};

/// HEARTBEAT.mavlink_version: MAVLink protocol version field (3 for MAVLink 1.0 and 2.0 alike).
const MAVLINK_VERSION_FIELD: u8 = 3;

/// HEARTBEAT of the sensor in `system_status` (STANDBY while calibrating or booting, ACTIVE
/// while estimating, CRITICAL on audio failure).
pub fn sensor_heartbeat(system_status: MavState) -> HEARTBEAT_DATA {
    HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GENERIC,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status,
        mavlink_version: MAVLINK_VERSION_FIELD,
    }
}
