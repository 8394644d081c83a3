//! SITL: a mock autopilot (ArduPilot-like and PX4-like), the vehicle it flies, the simulated
//! acoustic sensor and optical rangefinder, and the virtual-clock world that runs them in-process.

pub mod acoustic_sensor;
pub mod campaign;
pub mod mock_autopilot;
pub mod nodes;
pub mod rangefinder;
pub mod sensor;
pub mod sensor_fault;
pub mod true_state;
pub mod truth_report;
pub mod vehicle;
pub mod wall_truth;
pub mod world;
