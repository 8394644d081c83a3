//! WAV round trips (16/24-bit PCM, f32, several channels), WAV errors, and the geometry file.

use propsonar_sim::geometry::VehicleGeometry;
use propsonar_sim::geometry_file::{parse_geometry, to_toml, GeometryFileError};
use propsonar_sim::wav::{read_wav, write_wav, SampleFormat, WavError};

#[test]
fn wav_round_trip_every_format_and_channel_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (format, tolerance) in [
        (SampleFormat::Pcm16, 1.0 / 65536.0),
        (SampleFormat::Pcm24, 1.0 / 16.7e6),
        (SampleFormat::Float32, 0.0),
    ] {
        for channels in [1usize, 2, 5] {
            let data: Vec<Vec<f32>> = (0..channels)
                .map(|c| (0..1000).map(|i| ((i * (c + 3)) as f32 * 0.01).sin() * 0.9).collect())
                .collect();
            let path = dir.path().join(format!("{format:?}-{channels}.wav"));
            write_wav(&path, 48_000, &data, format).expect("write");
            let back = read_wav(&path).expect("read");
            assert_eq!(back.sample_rate_hz, 48_000);
            assert_eq!(back.channels.len(), channels);
            for (a, b) in data.iter().zip(&back.channels) {
                assert_eq!(a.len(), b.len());
                let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
                assert!(worst <= tolerance as f32, "{format:?} {channels}: {worst}");
            }
        }
    }
}

#[test]
fn wav_errors_are_typed() {
    let dir = tempfile::tempdir().expect("tempdir");
    assert!(matches!(read_wav(dir.path().join("missing.wav")), Err(WavError::Open { .. })));
    let junk = dir.path().join("junk.wav");
    std::fs::write(&junk, b"this is not a RIFF file at all").expect("write");
    assert!(matches!(read_wav(&junk), Err(WavError::Format { .. })));
    let ragged = [vec![0f32; 3], vec![0f32; 4]];
    assert!(matches!(
        write_wav(dir.path().join("x.wav"), 8000, &ragged, SampleFormat::Pcm16),
        Err(WavError::Shape { .. })
    ));
}

const DESIGN_EXAMPLE: &str = r#"
sound_speed_m_s = 343.0
mics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]   # ch0 = front (wall side), ch1 = rear
[[propeller]]
position = [-0.3575, -0.16, 0.0]
[[propeller]]
position = [-0.3575, 0.16, 0.0]
"#;

#[test]
fn geometry_file_parses_design_example_and_round_trips() {
    let g = parse_geometry(DESIGN_EXAMPLE, "g.toml").expect("valid");
    assert_eq!(g.propellers.len(), 2);
    assert_eq!(g.mics[1], [-0.0075, 0.0, 0.0]);
    let paper = VehicleGeometry::paper_vehicle();
    assert_eq!(parse_geometry(&to_toml(&paper), "x").expect("round trip"), paper);
}

#[test]
fn geometry_file_errors_name_the_field_in_one_line() {
    let cases = [
        (DESIGN_EXAMPLE.replace("sound_speed_m_s = 343.0", ""), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("343.0", "\"fast\""), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("343.0", "-1.0"), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("mics = [[0.0075, 0.0, 0.0], ", "mics = ["), "mics"),
        (
            DESIGN_EXAMPLE.replace("position = [-0.3575, 0.16, 0.0]", "position = [-0.3575, 0.16]"),
            "position",
        ),
        (
            DESIGN_EXAMPLE
                .replace("position = [-0.3575, 0.16, 0.0]", "positon = [-0.3575, 0.16, 0.0]"),
            "positon",
        ),
        (format!("{DESIGN_EXAMPLE}\nspeed = 3\n"), "speed"),
    ];
    for (text, field) in cases {
        let err = parse_geometry(&text, "g.toml").expect_err(field);
        let msg = err.to_string();
        assert!(msg.contains(field) && msg.contains("g.toml") && !msg.contains('\n'), "{msg}");
        assert!(matches!(err, GeometryFileError::Parse { .. } | GeometryFileError::Field { .. }));
    }
}
