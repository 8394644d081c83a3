//! propsonar-dsp: the wall-distance estimator of propsonar. Two mics hear the propellers directly
//! and again off a wall; the beam (paper, Algorithm 1) or channel (Cal21) method turns each frame
//! into a delay series, and the extraction turns its echo peak into a distance with a quality.
//!
//! `no_std`, no allocator, fixed-size state. The FFT is behind [`Fft`]: [`MicroFft`] always,
//! [`RustFft`] with the `std` feature. Audio is f32 in [-1, 1]; channel 0 = front (wall side) mic.
//!
//! ```
//! use propsonar_dsp::{Estimator, EstimatorConfig, Geometry};
//! let geometry = Geometry::paper_vehicle();
//! let mut estimator = Estimator::<propsonar_dsp::MicroFft>::new(EstimatorConfig::default(), &geometry)?;
//! let silence = [0.0f32; 2048];
//! let estimate = estimator.process_frame(&silence, &silence)?;
//! assert!(!estimate.detected);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]

pub mod adaptive;
pub mod array;
mod beam;
pub mod config;
pub mod estimator;
mod extract;
pub mod fft;
pub mod framer;
pub mod geometry;
#[cfg(feature = "toml")]
pub mod geometry_file;
mod phasor;
mod plan;
mod refine;

pub use adaptive::AdaptiveEstimator;
pub use config::{
    Averaging, ConfigError, DirectPath, EstimatorConfig, Extraction, FrameError, Method,
    ParseEnumError, PeakSignal, SpectralWindow, Steering, Weighting,
};
pub use estimator::{Estimate, Estimator};
#[cfg(feature = "std")]
pub use fft::RustFft;
pub use fft::{Fft, MicroFft};
pub use framer::{Framer, FramerError, Pushed};
pub use geometry::{Geometry, GeometryError, MAX_PROPELLERS};
