//! propsonar firmware application: audio framing, scheduling, MAVLink in and out, parameters,
//! persistence and calibration for the Teensy 4.0 sensor. Pure logic fed with time, audio slots
//! and bytes; the board code (src/board/, microcontroller only) moves them.
#![cfg_attr(not(any(test, feature = "std")), no_std)]

pub mod app;
pub mod audio;
pub mod calibration;
pub mod fixture;
pub mod led;
/// The Teensy 4.0 memory split (FlexRAM banks, stack, flash program region), shared with build.rs.
pub mod memory_layout;
pub mod params;
pub mod replay;
pub mod storage;
pub mod telemetry;
pub mod tx_queue;
pub mod wire;

pub use app::{App, BoardInfo, Port, TEENSY_SAMPLE_RATE_HZ};
pub use tx_queue::TxQueue;
