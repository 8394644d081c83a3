//! The controller's output: a position or velocity setpoint along the wall normal, expressed both
//! relative to the vehicle (for BODY_OFFSET_NED / BODY_NED frames) and in LOCAL_NED.

use super::events::HoldReason;

/// What is commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SetpointKind {
    /// Go to a position.
    Position {
        /// Offset from the vehicle's (extrapolated) current position in the body frame, with body x
        /// along the wall normal (towards the wall), y right, z down (m). For BODY_OFFSET_NED.
        body_offset_m: [f64; 3],
        /// The same target in LOCAL_NED (m). For PX4 (LOCAL_NED frame).
        target_ned_m: [f64; 3],
    },
    /// Fly at a velocity.
    Velocity {
        /// Along the wall normal, positive towards the wall (m/s).
        forward_m_s: f64,
        /// The same in LOCAL_NED (m/s).
        velocity_ned_m_s: [f64; 3],
    },
}

/// One setpoint for the autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub kind: SetpointKind,
    /// Heading to hold (rad, NED yaw): the wall normal's heading latched at start.
    pub yaw_rad: f64,
    /// The wall distance this setpoint aims for, by the controller's wall estimate (m); `None`
    /// when the wall is not known yet.
    pub commanded_distance_m: Option<f64>,
    /// Set when this is a hold (and why).
    pub hold: Option<HoldReason>,
}

impl Setpoint {
    /// Commanded motion towards the wall, for logs: the forward offset or velocity.
    pub fn forward_value(&self) -> f64 {
        match self.kind {
            SetpointKind::Position { body_offset_m, .. } => body_offset_m[0],
            SetpointKind::Velocity { forward_m_s, .. } => forward_m_s,
        }
    }
}
