//! propsonar-autopilot: the MAVLink edge towards ArduPilot and PX4. Flight modes per flavour, the
//! autopilot session (handshake, arming, mode changes, ACKs, setpoint encoding) and the companion
//! core that wires a session to a wall-hold mission runner. Sans-IO: messages and time in.

pub mod companion;
pub mod full_range;
pub mod modes;
pub mod session;
pub mod streams;

pub use companion::{CompanionCore, Feedback};
pub use modes::Flavour;
pub use session::{
    AutopilotSession, ForeignCounters, Handshake, Observation, RangeSource, ReleaseStatus,
    SessionConfig,
};
