//! Wall-hold controller: a sans-IO core that turns wall-distance estimates and vehicle state into
//! position or velocity setpoints along the wall normal, with its own safety rules.
//!
//! No I/O and no clock here: every input carries `now_s` (seconds on the caller's clock, virtual or
//! real); the MAVLink edges (`autopilot_session`) translate to and from frames.

pub mod autopilot_modes;
pub mod autopilot_session;
pub mod config;
pub mod events;
pub mod inputs;
pub mod setpoint;
pub mod wall_filter;
pub mod wall_hold;

pub use config::{ConfigError, ControlLaw, ControllerConfig, OutputKind};
pub use events::{ControlEvent, DisengageReason, HoldReason, RejectReason, TimedEvent};
pub use inputs::{LocalPosition, RangeSample, Target, VehicleStatus};
pub use setpoint::{Setpoint, SetpointKind};
pub use wall_hold::{EngageState, WallHoldController};

#[cfg(test)]
mod tests;
