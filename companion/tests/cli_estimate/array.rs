//! `propsonar simulate` and `propsonar estimate` with a 4-mic geometry end to end through the
//! real binary: a fixed-seed simulated scene (the shipped 35 mm square, recorded propellers,
//! 20 dB, the wall 0.3 m away turned 22.5 deg right) as a 4-channel WAV, the same scene the array
//! eval renders in process (checked sample for sample); the CSV's angle columns and the JSON
//! lines carry the scene's distance and azimuth within the array estimator's accuracy there
//! (docs/results/array-sweep.csv: 0.95 deg RMS); bad input is refused with exit code 2.

use std::path::{Path, PathBuf};

use super::{assert_input_error, median, propsonar};

use propsonar_audio::{open_wav_input, write_wav, SampleFormat};
use propsonar_eval::array::run::{render, ArrayScene};

const DISTANCE_M: f64 = 0.3;
const AZIMUTH_DEG: f64 = 22.5;
/// Estimates before this (s) are the average settling.
const SETTLE_S: f64 = 1.0;

fn square_geometry() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/geometry/square-35mm.toml")
        .display()
        .to_string()
}

/// The scene as a 4-channel float WAV in `dir`, by `propsonar simulate`; checked against the
/// array eval's own rendering of it.
fn render_scene(dir: &Path) -> PathBuf {
    let wav = dir.join("square.wav");
    let out = propsonar(&[
        "simulate",
        "--geometry",
        &square_geometry(),
        "--distance",
        &DISTANCE_M.to_string(),
        "--wall-azimuth",
        &AZIMUTH_DEG.to_string(),
        "--duration",
        "2.5",
        "--seed",
        "16",
        "--format",
        "f32",
        "--out",
        &wav.display().to_string(),
    ]);
    assert!(out.status.success(), "simulate: {}", String::from_utf8_lossy(&out.stderr));
    let spec = ArrayScene::turned("square", DISTANCE_M, AZIMUTH_DEG, 2.5, 16);
    let (audio, _) = render(&spec).expect("renders");
    let mut file = open_wav_input(&wav).expect("opens");
    assert_eq!(file.channels(), 4);
    let mut block = Vec::new();
    let mut got = vec![Vec::new(); 4];
    while file.read_block(&mut block, 1 << 16).expect("reads") > 0 {
        for (g, b) in got.iter_mut().zip(&block) {
            g.extend_from_slice(b);
        }
    }
    assert_eq!(got, audio, "simulate renders the eval's scene");
    wav
}

#[test]
fn a_four_mic_recording_gives_the_walls_distance_and_azimuth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = render_scene(dir.path());
    let wav = wav.display().to_string();
    let geometry = square_geometry();

    let out = propsonar(&["estimate", &wav, "--geometry", &geometry]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(
            "time_s,distance_m,delay_s,quality,azimuth_deg,elevation_deg,azimuth_sigma_deg,\
             elevation_sigma_deg"
        )
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().expect("number")).collect();
            assert_eq!(f.len(), 8, "{l}");
            f
        })
        .collect();
    // 2.5 s at 44.1 kHz in 2048-sample frames: 53 estimates, the first at the end of frame 1.
    assert_eq!(rows.len(), 53);
    assert!((rows[0][0] - 2048.0 / 44_100.0).abs() < 1e-5);
    let settled: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] > SETTLE_S).collect();
    let distance = median(settled.iter().map(|r| r[1]).collect());
    let azimuth = median(settled.iter().map(|r| r[4]).collect());
    assert!((distance - DISTANCE_M).abs() < 0.02, "median distance {distance}");
    assert!((azimuth - AZIMUTH_DEG).abs() < 3.0, "median azimuth {azimuth}");
    let within = settled.iter().filter(|r| (r[1] - DISTANCE_M).abs() < 0.02).count();
    assert!(within * 10 >= settled.len() * 8, "{within} of {} within 20 mm", settled.len());
    let az_within = settled.iter().filter(|r| (r[4] - AZIMUTH_DEG).abs() < 5.0).count();
    assert!(az_within * 10 >= settled.len() * 8, "{az_within} of {} within 5 deg", settled.len());
    for r in &settled {
        assert!(r[6] > 0.0 && r[6] < 60.0 && r[7] > 0.0, "sigmas {r:?}");
    }

    // JSON lines: the same estimates, with the angle fields.
    let out = propsonar(&["estimate", &wav, "--geometry", &geometry, "--format", "jsonl"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let records: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(records.len(), rows.len());
    for (v, r) in records.iter().zip(&rows) {
        let get = |k: &str| v.get(k).and_then(serde_json::Value::as_f64).expect(k);
        assert_eq!(get("distance_m"), r[1]);
        assert_eq!(get("azimuth_deg"), r[4]);
        assert_eq!(get("elevation_deg"), r[5]);
        assert_eq!(get("azimuth_sigma_deg"), r[6]);
        assert_eq!(get("elevation_sigma_deg"), r[7]);
        assert!(v.get("detected").and_then(serde_json::Value::as_bool).is_some());
    }
}

#[test]
fn an_array_geometry_refuses_too_few_channels_and_two_mic_flags() {
    let dir = tempfile::tempdir().expect("tempdir");
    let geometry = square_geometry();
    let stereo = dir.path().join("stereo.wav");
    let tone: Vec<f32> = (0..44_100).map(|i| (i as f32 * 0.05).sin() * 0.1).collect();
    write_wav(&stereo, 44_100, &[tone.clone(), tone], SampleFormat::Pcm16).expect("writes");
    let stereo = stereo.display().to_string();
    assert_input_error(&propsonar(&["estimate", &stereo, "--geometry", &geometry]), "4 mics");

    let wav = render_scene(dir.path()).display().to_string();
    for flag in [["--method", "beam"], ["--extract", "paper"]] {
        let out = propsonar(&["estimate", &wav, "--geometry", &geometry, flag[0], flag[1]]);
        assert_input_error(&out, "two-mic");
    }
    let png = dir.path().join("x.png").display().to_string();
    assert_input_error(
        &propsonar(&["estimate", &wav, "--geometry", &geometry, "--plot", &png]),
        "--plot",
    );
    assert_input_error(
        &propsonar(&["estimate", &wav, "--geometry", &geometry, "--frame-len", "1000"]),
        "array config",
    );
}
