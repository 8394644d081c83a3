//! What the controller is fed: range estimates, local position, heading, arming/mode status and
//! the mission's target distance. Plain values; the MAVLink edge fills them from frames.

/// One wall-distance estimate (acoustic or optical), as received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSample {
    /// Distance from the array centre to the wall along the body forward axis (m).
    pub distance_m: f64,
    /// 0..=100 (DISTANCE_SENSOR signal_quality: 0 unknown, 1 invalid, 100 best).
    pub quality: u8,
    /// Measurement variance (m^2) when the sender reports one.
    pub variance_m2: Option<f64>,
}

/// The vehicle's local position and velocity (LOCAL_POSITION_NED).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    pub position_ned_m: [f64; 3],
    pub velocity_ned_m_s: [f64; 3],
}

/// Arming and mode as read from the autopilot's HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VehicleStatus {
    pub armed: bool,
    /// The autopilot is in the mode that takes companion setpoints (GUIDED / OFFBOARD).
    pub companion_mode: bool,
}

/// The wall distance the mission wants now, and how fast it is changing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub distance_m: f64,
    /// d(distance)/dt (m/s), used as feed-forward by the tracking law.
    pub rate_m_s: f64,
}

impl Target {
    /// A constant target distance.
    pub fn hold_at(distance_m: f64) -> Self {
        Target { distance_m, rate_m_s: 0.0 }
    }
}
