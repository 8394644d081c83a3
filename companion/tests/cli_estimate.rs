//! `propsonar simulate` and `propsonar estimate` end to end through the real binary: distances
//! on generated files, output formats, the heatmap, and every bad-input case (exit code 2 with a
//! one-line message naming the problem).

use std::path::Path;
use std::process::{Command, Output};

/// The same with a 4-mic geometry.
#[path = "cli_estimate/array.rs"]
mod array;

fn propsonar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run propsonar")
}

fn simulate(dir: &Path, name: &str, extra: &[&str]) -> String {
    let wav = dir.join(name).display().to_string();
    let mut args = vec!["simulate", "--out", wav.as_str()];
    args.extend_from_slice(extra);
    let out = propsonar(&args);
    assert!(out.status.success(), "simulate failed: {}", String::from_utf8_lossy(&out.stderr));
    wav
}

/// (time_s, distance_m, delay_s, quality) rows of estimate's CSV.
fn parse_csv(stdout: &[u8]) -> Vec<(f64, f64, f64, u8)> {
    let text = String::from_utf8_lossy(stdout);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time_s,distance_m,delay_s,quality"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 4, "{l}");
            let num = |i: usize| f[i].parse::<f64>().expect("number");
            (num(0), num(1), num(2), f[3].parse::<u8>().expect("quality"))
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn assert_input_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let line = err
        .lines()
        .rfind(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no error line in {err}"));
    assert!(line.contains(needle), "'{line}' should name '{needle}'");
    assert_eq!(err.lines().filter(|l| l.starts_with("error")).count(), 1, "{err}");
}

#[test]
fn estimate_finds_the_simulated_wall() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (d, source) in [(0.4, "recorded"), (1.0, "white")] {
        let dist = d.to_string();
        let wav = simulate(
            dir.path(),
            &format!("wall-{d}.wav"),
            &["--distance", &dist, "--duration", "3", "--source", source],
        );
        assert!(dir.path().join(format!("wall-{d}.truth.csv")).exists());
        let out = propsonar(&["estimate", &wav]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let rows = parse_csv(&out.stdout);
        // 3 s at 44.1 kHz in 2048-sample frames: 64 estimates, the first at 46 ms.
        assert_eq!(rows.len(), 64);
        assert!((rows[0].0 - 2048.0 / 44_100.0).abs() < 1e-5);
        let settled: Vec<f64> = rows.iter().filter(|r| r.0 > 1.5).map(|r| r.1).collect();
        let m = median(settled.clone());
        assert!((m - d).abs() < 0.02, "{source} at {d} m: median estimate {m}");
        let good =
            settled.iter().filter(|&&x| (x - d).abs() < 0.02).count() as f64 / settled.len() as f64;
        assert!(good > 0.8, "{source} at {d} m: only {good} within 20 mm");
    }
}

#[test]
fn estimate_formats_methods_and_plot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = simulate(
        dir.path(),
        "ramp.wav",
        &[
            "--distance",
            "0.3",
            "--to",
            "0.5",
            "--motion",
            "ramp",
            "--duration",
            "2",
            "--format",
            "f32",
        ],
    );
    let png = dir.path().join("ramp.png").display().to_string();
    let out = propsonar(&[
        "estimate",
        &wav,
        "--format",
        "jsonl",
        "--method",
        "channel",
        "--extract",
        "paper",
        "--plot",
        &png,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut n = 0;
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("json line");
        for key in ["time_s", "distance_m", "delay_s", "quality", "detected"] {
            assert!(v.get(key).is_some(), "{key} missing in {line}");
        }
        // A pair's records are the six fields only (the array's angle fields never appear).
        assert_eq!(v.as_object().map(|o| o.len()), Some(6), "{line}");
        n += 1;
    }
    assert_eq!(n, 43); // (2 s x 44100 - 2048) / 2048 + 1
    let bytes = std::fs::read(&png).expect("png written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 20_000, "heatmap suspiciously small: {} bytes", bytes.len());
}

#[test]
fn estimate_rejects_bad_input_with_exit_code_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    // Mono WAV.
    let mono = d.join("mono.wav");
    propsonar_audio::write_wav(
        &mono,
        44_100,
        &[vec![0.0f32; 8192]],
        propsonar_audio::SampleFormat::Pcm16,
    )
    .expect("write");
    assert_input_error(&propsonar(&["estimate", &mono.display().to_string()]), "1 channel");
    // A sample rate the estimator cannot use.
    let slow = simulate(
        d,
        "slow.wav",
        &["--distance", "0.5", "--duration", "1", "--sample-rate", "4000", "--source", "white"],
    );
    assert_input_error(&propsonar(&["estimate", &slow]), "sample rate 4000 Hz");
    // Missing file, not a WAV.
    assert_input_error(
        &propsonar(&["estimate", &d.join("nope.wav").display().to_string()]),
        "nope.wav",
    );
    let junk = d.join("junk.wav");
    std::fs::write(&junk, "not audio").expect("write");
    assert_input_error(&propsonar(&["estimate", &junk.display().to_string()]), "junk.wav");
    // Geometry files with a missing, a wrong and an unknown field.
    let good =
        simulate(d, "ok.wav", &["--distance", "0.5", "--duration", "1", "--source", "white"]);
    // A data chunk cut short: the file is streamed, so the error comes mid-file, and still
    // nothing is written before it.
    let cut = d.join("cut.wav");
    let bytes = std::fs::read(&good).expect("read");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let out = propsonar(&["estimate", &cut.display().to_string()]);
    assert_input_error(&out, "cut.wav");
    assert!(out.stdout.is_empty(), "no partial output: {}", String::from_utf8_lossy(&out.stdout));
    let geometry = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).expect("write");
        p.display().to_string()
    };
    let missing = geometry(
        "missing.toml",
        "sound_speed_m_s = 343.0\n[[propeller]]\nposition = [-0.3, 0.1, 0.0]\n",
    );
    assert_input_error(&propsonar(&["estimate", &good, "--geometry", &missing]), "mics");
    let wrong = geometry("wrong.toml", "sound_speed_m_s = \"fast\"\nmics = [[0.0075, 0, 0], [-0.0075, 0, 0]]\n[[propeller]]\nposition = [-0.3, 0.1, 0.0]\n");
    assert_input_error(&propsonar(&["estimate", &good, "--geometry", &wrong]), "sound_speed_m_s");
    let unknown = geometry("unknown.toml", "sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]\n[[propeller]]\npos = [-0.3, 0.1, 0.0]\n");
    assert_input_error(&propsonar(&["estimate", &good, "--geometry", &unknown]), "pos");
    let three = geometry("three.toml", "sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0], [0.0, 0.01, 0.0]]\n[[propeller]]\nposition = [-0.3, 0.1, 0.0]\n");
    assert_input_error(&propsonar(&["estimate", &good, "--geometry", &three]), "mics");
    assert_input_error(
        &propsonar(&["estimate", &good, "--geometry", &d.join("none.toml").display().to_string()]),
        "none.toml",
    );
    // A config file with a misspelt key.
    let config = geometry("typo.toml", "csd_frame = 4\n");
    assert_input_error(&propsonar(&["estimate", &good, "--config", &config]), "csd_frame");
    // Bad method / frame length.
    assert_eq!(propsonar(&["estimate", &good, "--method", "sonar"]).status.code(), Some(2));
    assert_input_error(&propsonar(&["estimate", &good, "--frame-len", "1000"]), "frame_len");
}

#[test]
fn estimate_reads_stdin_and_refuses_all_nan_audio() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = simulate(
        dir.path(),
        "pipe.wav",
        &["--distance", "0.4", "--duration", "1", "--source", "white"],
    );
    let from_file = propsonar(&["estimate", &wav]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args(["estimate", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let bytes = std::fs::read(&wav).expect("read");
    {
        use std::io::Write;
        let mut stdin = child.stdin.take().expect("stdin");
        stdin.write_all(&bytes).expect("pipe the wav");
    }
    let from_stdin = child.wait_with_output().expect("wait");
    assert!(from_stdin.status.success());
    assert_eq!(from_stdin.stdout, from_file.stdout, "stdin and file give the same CSV");
    // All-NaN float audio: exit 2 with one line, nothing on stdout.
    let nan = dir.path().join("nan.wav");
    propsonar_audio::write_wav(
        &nan,
        44_100,
        &[vec![f32::NAN; 8192], vec![f32::NAN; 8192]],
        propsonar_audio::SampleFormat::Float32,
    )
    .expect("write");
    let out = propsonar(&["estimate", &nan.display().to_string()]);
    assert_input_error(&out, "NaN");
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn estimate_decodes_padded_containers_to_the_right_distance() {
    // The issue-15 case: 16-bit samples in 4-byte containers read as 0.04 m for a 0.30 m wall.
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = simulate(
        dir.path(),
        "w.wav",
        &["--distance", "0.3", "--duration", "2", "--source", "white"],
    );
    let plain = propsonar(&["estimate", &wav]);
    let bytes = std::fs::read(&wav).expect("read");
    // canonical 44-byte header from hound: fmt at 12..36, data size at 40
    assert_eq!(&bytes[36..40], b"data");
    let samples = &bytes[44..];
    let mut padded = bytes[..44].to_vec();
    padded[32..34].copy_from_slice(&8u16.to_le_bytes()); // block_align 8: 4-byte containers
    let byte_rate = 44_100u32 * 8;
    padded[28..32].copy_from_slice(&byte_rate.to_le_bytes());
    for s in samples.chunks_exact(2) {
        padded.extend_from_slice(&[0, 0, s[0], s[1]]); // left-justified 16 in 32
    }
    let data_len = (padded.len() - 44) as u32;
    padded[40..44].copy_from_slice(&data_len.to_le_bytes());
    let riff_len = padded.len() as u32 - 8;
    padded[4..8].copy_from_slice(&riff_len.to_le_bytes());
    let path = dir.path().join("padded.wav");
    std::fs::write(&path, &padded).expect("write");
    let out = propsonar(&["estimate", &path.display().to_string()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.stdout, plain.stdout, "same samples, same estimates");
}

#[test]
fn simulate_rejects_bad_input_with_exit_code_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x.wav").display().to_string();
    assert_input_error(
        &propsonar(&["simulate", "--distance", "0.5", "--noise", "snr=loud", "--out", &out]),
        "snr",
    );
    assert_input_error(
        &propsonar(&["simulate", "--distance", "0.5", "--noise", "windy", "--out", &out]),
        "windy",
    );
    assert_input_error(
        &propsonar(&["simulate", "--distance", "0.5", "--motion", "step", "--out", &out]),
        "--to",
    );
    assert_input_error(&propsonar(&["simulate", "--distance", "0", "--out", &out]), "--distance");
    for (flag, value) in [
        ("--to", "nan"),
        ("--to", "-1"),
        ("--to", "1e9"),
        ("--duration", "inf"),
        ("--period", "0"),
        ("--at", "-2"),
        ("--sample-rate", "5"),
    ] {
        let arg = format!("{flag}={value}"); // `--to=-1`: clap reads a bare -1 as a flag
        let o =
            propsonar(&["simulate", "--distance", "0.5", "--motion", "ramp", &arg, "--out", &out]);
        assert_input_error(&o, flag);
    }
    // An hour at 400 kHz is more than a WAV holds: refused up front, nothing written.
    let o = propsonar(&[
        "simulate",
        "--distance",
        "0.5",
        "--duration",
        "3600",
        "--sample-rate",
        "400000",
        "--out",
        &out,
    ]);
    assert_input_error(&o, "more than a WAV file holds");
    assert!(!Path::new(&out).exists());
    assert_input_error(
        &propsonar(&["simulate", "--distance", "0.5", "--source", "jet", "--out", &out]),
        "jet",
    );
    // A missing recording names the file.
    let empty = tempfile::tempdir().expect("tempdir");
    let o = Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args([
            "simulate",
            "--distance",
            "0.5",
            "--duration",
            "0.5",
            "--source",
            "recorded",
            "--out",
            &out,
        ])
        .env("PROPSONAR_DATA_DIR", empty.path())
        .output()
        .expect("run");
    assert_input_error(&o, "crazyflie-motor1-48k.wav");
}
