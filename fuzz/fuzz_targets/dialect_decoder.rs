//! Fuzzes the dialect's stream decoder: any bytes, fed in two pushes (a frame may straddle them),
//! must decode or be counted as garbage without a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use propsonar_dialect::{Decoder, MavMessage};

fuzz_target!(|data: &[u8]| {
    let mut decoder: Decoder<MavMessage> = Decoder::new();
    let (first, second) = data.split_at(data.len() / 2);
    for part in [first, second] {
        for event in decoder.feed(part) {
            let _ = event;
        }
    }
});
