//! Fuzzes every TOML loader a user feeds a file to: the first byte picks one, the rest is the file
//! (invalid UTF-8 replaced, as a text file would be refused anyway). Each must return the value or
//! a one-line error, never panic, and what it accepts must be usable: the run config's links and
//! router options build, a mission runs its targets, an estimator config and a geometry build an
//! estimator. The seeds carry extreme numbers (0, negative, NaN, inf, 1e20, 1e-20, u64::MAX).
#![no_main]

use libfuzzer_sys::fuzz_target;
use propsonar_control::mission::{Mission, MissionRunner};
use propsonar_control::{ControllerConfig, Instant};
use propsonar_dsp::geometry_file::parse_geometry;
use propsonar_dsp::{Estimator, EstimatorConfig, Geometry, RustFft};
use propsonar_router::config::RunConfig;

/// Mission times probed per accepted mission.
const MISSION_PROBES: u32 = 64;

fuzz_target!(|data: &[u8]| {
    let Some((&which, file)) = data.split_first() else { return };
    let text = String::from_utf8_lossy(file);
    match which % 4 {
        0 => run_config(&text),
        1 => mission(&text),
        2 => estimator_config(&text),
        _ => geometry(&text),
    }
});

/// An error message is one line.
fn one_line(message: String) {
    assert!(!message.contains('\n'), "a multi-line error: {message:?}");
}

fn run_config(text: &str) {
    match RunConfig::from_toml(text, "fuzz.toml") {
        Ok(config) => {
            let _ = config.router_options();
            // Key files do not exist here: an error, one line, never a panic.
            if let Err(e) = config.link_configs() {
                one_line(e.to_string());
            }
        }
        Err(e) => one_line(e.to_string()),
    }
}

fn mission(text: &str) {
    let mission = match Mission::parse(text, "fuzz.toml") {
        Ok(mission) => mission,
        Err(e) => return one_line(e.to_string()),
    };
    let duration = mission.duration_s();
    for i in 0..=MISSION_PROBES {
        let target = mission.target_at(duration * f64::from(i) / f64::from(MISSION_PROBES));
        let _ = target;
    }
    if let Ok(mut runner) = MissionRunner::new(mission, ControllerConfig::default()) {
        runner.start(Instant::ZERO);
        let _ = runner.tick(Instant::from_secs_f64(duration.min(1e6)), None);
    }
}

fn estimator_config(text: &str) {
    let config: EstimatorConfig = match toml::from_str(text) {
        Ok(config) => config,
        // What `propsonar estimate --config` reports: the decoder's first line.
        Err(e) => return one_line(e.message().lines().next().unwrap_or("").to_string()),
    };
    match config.validate() {
        Ok(()) => build_estimator(config, &Geometry::paper_vehicle()),
        Err(e) => one_line(e.to_string()),
    }
}

fn geometry(text: &str) {
    match parse_geometry(text, "fuzz.toml") {
        Ok(geometry) => match geometry.validate() {
            Ok(()) => build_estimator(EstimatorConfig::default(), &geometry),
            Err(e) => one_line(e.to_string()),
        },
        Err(e) => one_line(e.to_string()),
    }
}

/// An estimator from an accepted config: an error (capacity, plan) is fine, a panic is not.
fn build_estimator(config: EstimatorConfig, geometry: &Geometry) {
    if let Err(e) = Estimator::<RustFft>::new(config, geometry) {
        one_line(e.to_string());
    }
}
