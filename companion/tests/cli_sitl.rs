//! `propsonar sitl`'s fault flags: bad values are one-line errors with exit code 2, and a drop
//! window silences the node's link on virtual time (the node the CLI would run in real time).

use std::process::{Command, Output};

use propsonar::cli::sitl::{node, Args, SensorMethod};
use propsonar_autopilot::modes::Flavour;
use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;
use propsonar_router::node::{Instant, Node, Sender, VirtualDriver};

fn propsonar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_propsonar")).args(args).output().expect("run propsonar")
}

#[test]
fn bad_fault_flags_exit_2_with_one_line_naming_the_flag() {
    let link = "udp-server:127.0.0.1:0";
    for (flag, value) in [
        ("--drop-window", "5"),
        ("--drop-window", "1:0"),
        ("--drop-window", "-1:2"),
        ("--drop-window", "a:b"),
        ("--sensor-stall", "2:nan"),
        ("--loss", "1.5"),
        ("--outliers", "-0.1"),
        ("--loss", "NaN"),
    ] {
        let out = propsonar(&["sitl", "--link", link, "--method", "none", flag, value]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{flag} {value}: {stderr}");
        assert!(lines[0].contains(flag), "{flag} {value}: {stderr}");
    }
}

/// Records when each message arrived.
#[derive(Debug, Default)]
struct Recorder {
    at: Vec<Instant>,
}

impl Node for Recorder {
    fn handle_message(&mut self, now: Instant, _header: &MavHeader, _message: &MavMessage) {
        self.at.push(now);
    }
    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        None
    }
    fn poll_timeout(&self) -> Option<Instant> {
        None
    }
    fn handle_timeout(&mut self, _now: Instant) {}
}

fn args(drop_windows: &[&str]) -> Args {
    Args {
        links: vec!["udp-server:127.0.0.1:0".into()],
        autopilot: Flavour::ArduPilot,
        method: SensorMethod::None,
        wall_north: 3.0,
        start_distance: 0.2,
        sensor_only: false,
        rangefinder: true,
        sysid: 1,
        seed: 1,
        duration: None,
        drop_windows: drop_windows.iter().map(|s| s.to_string()).collect(),
        loss: None,
        sensor_stalls: Vec::new(),
        outliers: None,
        fault_seed: None,
        web: None,
    }
}

/// Runs the node the CLI builds for 4 s of virtual time; the arrival times at its peer.
fn arrivals(args: &Args) -> Vec<Instant> {
    let mut sitl = node(args).expect("valid flags");
    let mut peer = Recorder::default();
    let mut driver = VirtualDriver::new();
    driver.connect(0, 1);
    driver.run(&mut [sitl.as_mut(), &mut peer], 0, Instant::from_millis(4_000));
    peer.at
}

#[test]
fn a_drop_window_silences_the_link_in_its_window_only() {
    let clean = arrivals(&args(&[]));
    let in_window =
        |t: &&Instant| **t >= Instant::from_millis(1_000) && **t < Instant::from_millis(3_000);
    assert!(clean.iter().filter(in_window).count() > 50, "heartbeats and readings flow");
    let dropped = arrivals(&args(&["1:2"]));
    assert_eq!(dropped.iter().filter(in_window).count(), 0);
    assert!(dropped.iter().any(|t| *t < Instant::from_millis(1_000)));
    assert!(dropped.iter().any(|t| *t >= Instant::from_millis(3_000)));
}
