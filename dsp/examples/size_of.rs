//! Prints the estimator's state size (core::mem::size_of) for each capacity, the figure quoted in
//! docs/results/dsp-bench.md: `cargo run -p propsonar-dsp --example size_of`.

use propsonar_dsp::{Estimator, MicroFft};

fn main() {
    println!(
        "size_of::<Estimator<MicroFft, 1024>>() = {} bytes",
        core::mem::size_of::<Estimator<MicroFft, 1024>>()
    );
    println!(
        "size_of::<Estimator<MicroFft, 2048>>() = {} bytes",
        core::mem::size_of::<Estimator<MicroFft, 2048>>()
    );
    println!(
        "size_of::<Estimator<MicroFft, 4096>>() = {} bytes (the default type)",
        core::mem::size_of::<Estimator<MicroFft>>()
    );
    println!("128 KiB budget = {} bytes", 128 * 1024);
}
