//! propsonar-dialect integration tests: one binary, one module per concern.

mod commands;
mod crc;
mod decoder;
mod delay_series;
mod distance_sensor;
mod golden_frame;
mod message_ids;
mod obstacle_distance;
mod orientation;
mod params;
mod range;
mod reference;
mod roundtrip;
mod scanner;
mod upstream;
mod xml_drift;
