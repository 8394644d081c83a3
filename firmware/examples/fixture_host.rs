//! Host run of the recorded-frames fixture through the firmware app (the reference the QEMU
//! Cortex-M7 run is compared with in scripts/checks/50-firmware.sh).
//! cargo run --features std --example fixture_host -- fixtures/frames.bin

use std::process::ExitCode;

use propsonar_firmware::fixture::Fixture;
use propsonar_firmware::replay::{self, Replay};

fn main() -> ExitCode {
    let path = std::env::args().nth(1).unwrap_or_else(|| "fixtures/frames.bin".into());
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("fixture_host: {path}: {e}");
            return ExitCode::from(2);
        }
    };
    let fixture = match Fixture::parse(&bytes) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("fixture_host: {path}: not a fixture ({e:?})");
            return ExitCode::from(2);
        }
    };
    let slot = Box::leak(Box::new(std::mem::MaybeUninit::uninit()));
    let mut app = Box::new(replay::app_for(&fixture, slot));
    let mut replay = match Replay::new(&mut app, &fixture) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("fixture_host: {path}: {e:?}");
            return ExitCode::from(2);
        }
    };
    println!("{}", replay.header());
    let mut slots = vec![0u32; 2 * fixture.frame_len];
    for i in 0..fixture.frame_count {
        fixture.frame_slots(i, &mut slots);
        println!("{}", replay.step(i, fixture.wall_distance_m(i), &slots));
    }
    ExitCode::SUCCESS
}
