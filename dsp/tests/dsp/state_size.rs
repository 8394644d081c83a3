//! The estimator's state at N = 2048 fits the 128 KiB budget of issue 2 (no heap: the whole
//! state is the struct). `cargo run -p propsonar-dsp --example size_of` prints the figures.

use propsonar_dsp::{Estimator, MicroFft};

#[test]
fn state_at_2048_is_under_128_kib() {
    let size = core::mem::size_of::<Estimator<MicroFft, 2048>>();
    assert!(size < 128 * 1024, "{size} bytes");
    // the default type (any frame length up to 4096) is the same layout at twice the capacity
    assert!(core::mem::size_of::<Estimator<MicroFft>>() < 2 * 128 * 1024);
}
