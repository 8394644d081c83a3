//! propsonar-dsp's integration tests, one binary made of modules (one link instead of ten).
//! Every random signal is seeded (common::SEED); the seed is printed with each failure.

mod common;

mod adaptive;
mod array;
mod backends_agree;
mod config_errors;
mod echo_analytic;
mod fft_backends;
mod geometry;
#[cfg(feature = "toml")]
mod geometry_file;
mod golden_bits;
mod paper_rule;
mod pipeline_reference;
mod robustness;
mod state_size;
mod tracking;
mod two_mic_unchanged;
