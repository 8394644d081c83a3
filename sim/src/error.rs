//! Errors of the simulator: bad scene parameters, unreadable recordings, wrong output buffers.

use std::path::PathBuf;

/// Everything that can go wrong building or running a [`crate::Simulator`].
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scene parameter is out of range; the string names it.
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    /// A recording used as a source could not be loaded.
    #[error("propeller recording {}: {source}", path.display())]
    Recording {
        /// The file that was asked for.
        path: PathBuf,
        /// Why it failed.
        source: propsonar_audio::WavError,
    },
    /// `render_block` was given the wrong number of channels or channels of different lengths.
    #[error("output buffers: expected {expected} channels of equal length, got {got}")]
    OutputShape {
        /// Number of microphones in the scene.
        expected: usize,
        /// What was passed (channel count, or a description of the mismatch).
        got: String,
    },
}
