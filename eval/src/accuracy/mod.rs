//! The accuracy evaluation of issue 3 (`propsonar eval`): simulated scenes from easy to hard,
//! run through the estimator, summarised into tables, CSV and plots under docs/results/.

pub mod conditions;
pub mod heatmaps;
pub mod matrix;
pub mod paper_figure;
pub mod parallel;
pub mod report;
pub mod run;
pub mod scenes;
pub mod stats;
pub mod step;
pub mod truth;
pub mod variants;
