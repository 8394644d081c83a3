//! Host tests of the firmware app through its public API, as the board drives it: synthetic
//! two-mic audio as I2S slots, MAVLink bytes in, and the bytes it emits decoded with the full
//! propsonar dialect (not the firmware's own message subset).

mod support;

mod audio_and_led;
mod commands;
mod params;
mod robustness;
mod senders;
mod streams;
mod timing;
