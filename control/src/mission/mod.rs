//! Scripted wall-hold missions: TOML segment lists, a sans-IO runner that feeds the controller its
//! target and logs every control tick, the CSV log, and the paper's closed-loop metrics.

pub mod log;
pub mod metrics;
pub mod runner;
pub mod segments;

pub use log::{write_csv, write_row, LogRow, CSV_HEADER};
pub use metrics::{MissionMetrics, SineMetrics, SquareMetrics};
pub use runner::{MissionRunner, RunnerState};
pub use segments::{Mission, MissionError, Segment};
