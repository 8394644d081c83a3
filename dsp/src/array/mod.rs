//! Microphone arrays (2..=8 mics, any geometry): the M x M cross-spectral average, beams steered
//! at any direction (delay-and-sum, null-steering towards the propellers), the fan scan, and the
//! wall plane (normal and distance) it implies. no_std, no allocator, like the two-mic path, which
//! this module does not touch.

pub mod ambient;
pub mod config;
pub mod csd;
pub mod estimator;
pub mod geometry;
#[cfg(feature = "toml")]
pub mod geometry_file;
pub(crate) mod projected;
pub mod scan;
pub mod steering;
pub mod wall;

pub use config::{ArrayConfig, ArrayConfigError, MAX_LOOKS};
pub use csd::CsdMatrix;
pub use estimator::{ArrayEstimate, ArrayEstimator};
pub use geometry::{
    angles_from_direction, direction_from_angles, ArrayGeometry, ArrayGeometryError, EchoModel,
    MAX_MICS, MIN_MICS,
};
pub use scan::LookPeak;
pub use steering::BeamForm;
pub use wall::{fit_wall, WallPlane};
