//! propsonar-sim: what the microphones of a multirotor near reflectors hear.
//!
//! A [`Scene`] (vehicle geometry, reflecting planes, noise sources, sensor imperfections) is rendered
//! by a [`Simulator`] block by block at any block size, with the wall distance given as a function of
//! time; results do not depend on the block size. Reflections use the image-source method in 3-D with
//! exact (windowed-sinc) fractional delays, 1/r spreading and retarded-time geometry, so motion gives
//! correct delays and Doppler. Everything is seeded and deterministic. WAV I/O is propsonar-audio.

pub mod data;
pub mod dsp_geometry;
pub mod error;
pub mod fractional_delay;
pub mod geometry;
pub mod motion;
pub mod noise;
pub mod orientation;
pub mod paths;
pub mod propeller;
pub mod recording;
pub mod reflection;
pub mod resample;
pub mod scene;
pub mod signal;
pub mod simulator;

pub use error::SimError;
pub use geometry::VehicleGeometry;
pub use motion::Motion;
pub use scene::{
    ActuatorNoise, AmbientSource, Mic, NoiseColor, Plane, PlaneAxis, Reflection, Scene, SelfNoise,
    Source,
};
pub use signal::SignalModel;
pub use simulator::Simulator;
