//! propsonar-control: the wall-hold controller, a sans-IO core that turns wall-distance estimates
//! and vehicle state into position or velocity setpoints along the wall normal, with its own
//! safety rules; and scripted missions (segments, runner, CSV log, the paper's metrics).
//! `yaw_hold`: the optional heading normal to the wall from an array's measured angle (off by
//! default).
//!
//! No I/O and no clock here: every input carries `now` (a `propsonar_time::Instant` on the caller's
//! clock, virtual or real); the MAVLink edge (propsonar-autopilot) translates to and from frames.

pub mod config;
pub mod events;
pub mod inputs;
pub mod mission;
pub mod plausibility;
pub mod setpoint;
pub mod wall_filter;
pub mod wall_hold;
pub mod yaw_hold;

pub use config::{ConfigError, ControlLaw, ControllerConfig, OutputKind};
pub use events::{ControlEvent, DisengageReason, HoldReason, RejectReason, TimedEvent};
pub use inputs::{LocalPosition, RangeSample, Target, VehicleStatus};
pub use plausibility::Implausible;
pub use propsonar_time::{Duration, Instant};
pub use setpoint::{Setpoint, SetpointKind};
pub use wall_hold::{EngageState, WallHoldController};
pub use yaw_hold::{YawHold, YawHoldConfig};

#[cfg(test)]
mod tests;
