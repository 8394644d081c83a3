//! `propsonar mission` and `propsonar sitl` on bad input: one-line errors, exit code 2, nothing
//! flown; output paths checked before anything starts; SIGTERM ends a mission cleanly.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn propsonar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_propsonar")).args(args).output().expect("run propsonar")
}

fn assert_input_error(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    assert!(lines[0].contains(needle), "{needle:?} not in {stderr}");
}

const SQUARE: &str = "name = \"q\"\n[[segment]]\nkind = \"square\"\nlow_m = 0.12\nhigh_m = 0.2\nhalf_period_s = 1e-9\nhalf_periods = 1000000000\n";
const OK_MISSION: &str =
    "name = \"ok\"\n[[segment]]\nkind = \"hold\"\ndistance_m = 0.2\nduration_s = 2\n";

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path.display().to_string()
}

#[test]
fn a_billion_nanosecond_levels_are_refused_with_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = write(dir.path(), "q.toml", SQUARE);
    let log = dir.path().join("m.csv").display().to_string();
    let out = propsonar(&["mission", &mission, "--link", "udp-client:127.0.0.1:9", "--log", &log]);
    assert_input_error(&out, "half_period_s");
    assert!(!Path::new(&log).exists(), "nothing written");
}

#[test]
fn log_paths_are_checked_before_anything_starts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = write(dir.path(), "ok.toml", OK_MISSION);
    let missing = dir.path().join("no-such-folder").join("m.csv").display().to_string();
    let out =
        propsonar(&["mission", &mission, "--link", "udp-client:127.0.0.1:9", "--log", &missing]);
    assert_input_error(&out, "does not exist");
    let existing = write(dir.path(), "old.csv", "keep me\n");
    let out =
        propsonar(&["mission", &mission, "--link", "udp-client:127.0.0.1:9", "--log", &existing]);
    assert_input_error(&out, "--force");
    assert_eq!(std::fs::read_to_string(&existing).expect("read"), "keep me\n");
}

#[test]
fn bad_flag_values_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = write(dir.path(), "ok.toml", OK_MISSION);
    let log = dir.path().join("m.csv").display().to_string();
    let base =
        ["mission", mission.as_str(), "--link", "udp-client:127.0.0.1:9", "--log", log.as_str()];
    for (flag, value, needle) in [
        ("--min-distance", "1e20", "min_distance_m"),
        ("--min-distance", "NaN", "min_distance_m"),
        ("--min-distance", "-1", "min_distance_m"),
        ("--sensor", "0:158", "system id"),
        ("--autopilot", "1", "SYS:COMP"),
    ] {
        let mut args = base.to_vec();
        let pair = format!("{flag}={value}");
        args.push(&pair);
        let out = propsonar(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{flag} {value}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(String::from_utf8_lossy(&out.stderr).contains(needle), "{flag} {value}");
    }
}

#[test]
fn sitl_with_a_huge_duration_is_refused_not_a_panic() {
    for d in ["1e20", "inf", "-1", "0"] {
        let duration = format!("--duration={d}");
        let out = propsonar(&["sitl", "--link", "udp-server:127.0.0.1:0", &duration]);
        assert_input_error(&out, "--duration");
    }
}

#[cfg(unix)]
#[test]
fn sigterm_ends_a_mission_with_its_log_on_disk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = write(dir.path(), "ok.toml", OK_MISSION);
    let log = dir.path().join("m.csv");
    // nobody answers on this port: the mission waits for an autopilot until told to stop
    let mut child = Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args(["mission", &mission, "--link", "udp-client:127.0.0.1:9", "--log"])
        .arg(&log)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let started = Instant::now();
    while !std::fs::read_to_string(&log).is_ok_and(|t| t.starts_with("time_s,")) {
        assert!(started.elapsed() < Duration::from_secs(20), "no log header");
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    assert!(killed.is_ok_and(|s| s.success()));
    let stopped = Instant::now();
    let out = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        assert!(stopped.elapsed() < Duration::from_secs(10), "still running after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = std::io::read_to_string(child.stderr.take().expect("stderr")).expect("stderr");
    assert_eq!(out.code(), Some(1), "{stderr}");
    assert!(stderr.contains("mission stopped"), "{stderr}");
    assert!(std::fs::read_to_string(&log).expect("log").starts_with("time_s,"));
}
