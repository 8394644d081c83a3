//! PNG figures: the delay-time heatmap of `propsonar estimate --plot` and the evaluation's charts.
//!
//! plotters draws text through ab_glyph with the DejaVu Sans font bundled in `companion/assets/`.

pub mod charts;
pub mod colormap;
pub mod font;
pub mod heatmap;
pub mod look_map;

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// The output file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

impl PlotError {
    /// Wraps any plotters error for `path`.
    pub fn new(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self { path: path.display().to_string(), message: e.to_string() }
    }
}
