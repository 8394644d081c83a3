//! Configuration: every frame size 512..=4096 at sample rates across 8-96 kHz (including the
//! Teensy's 44117.647 Hz) works with the defaults; bad values give the matching typed error.

use propsonar_dsp::{
    Averaging, ConfigError, Estimator, EstimatorConfig, Extraction, Geometry, GeometryError,
    Method, MicroFft, PeakSignal, SpectralWindow, Steering, Weighting,
};
use std::str::FromStr;

/// A Teensy 4 audio clock: 600 MHz / 13600.
const TEENSY_AUDIO_RATE_HZ: f64 = 44_117.647;

#[test]
fn every_frame_size_and_rate_works() {
    let geometry = Geometry::paper_vehicle();
    for rate in
        [8_000.0, 16_000.0, 22_050.0, 44_100.0, TEENSY_AUDIO_RATE_HZ as f32, 48_000.0, 96_000.0]
    {
        for n in [512, 1024, 2048, 4096] {
            let config = EstimatorConfig::with_frame(rate, n);
            let mut est = Estimator::<MicroFft>::new(config, &geometry)
                .unwrap_or_else(|e| panic!("rate {rate} n {n}: {e}"));
            let noise: Vec<f32> = (0..n).map(|i| ((i * 7919) % 113) as f32 / 113.0 - 0.5).collect();
            let e = est.process_frame(&noise, &noise).expect("frame");
            assert!(e.distance_m.is_finite());
            assert_eq!(est.delay_series().len(), n / 2);
        }
    }
}

fn err(config: EstimatorConfig) -> ConfigError {
    Estimator::<MicroFft>::new(config, &Geometry::paper_vehicle()).expect_err("invalid config")
}

#[test]
fn invalid_configs_give_typed_errors() {
    let d = EstimatorConfig::default;
    assert_eq!(
        err(EstimatorConfig { frame_len: 1000, ..d() }),
        ConfigError::FrameLen { got: 1000 }
    );
    assert_eq!(
        err(EstimatorConfig { frame_len: 8192, ..d() }),
        ConfigError::FrameLen { got: 8192 }
    );
    assert_eq!(err(EstimatorConfig { frame_len: 256, ..d() }), ConfigError::FrameLen { got: 256 });
    assert!(matches!(
        err(EstimatorConfig { sample_rate_hz: 7_999.0, ..d() }),
        ConfigError::SampleRate { .. }
    ));
    assert!(matches!(
        err(EstimatorConfig { sample_rate_hz: f32::NAN, ..d() }),
        ConfigError::SampleRate { .. }
    ));
    assert_eq!(
        err(EstimatorConfig { csd_frames: 0, ..d() }),
        ConfigError::CsdFrames { got: 0, max: 64 }
    );
    assert_eq!(
        err(EstimatorConfig { hop_len: 0, ..d() }),
        ConfigError::HopLen { got: 0, frame_len: 2048 }
    );
    assert!(matches!(
        err(EstimatorConfig { band_low_hz: 9_000.0, band_high_hz: 8_000.0, ..d() }),
        ConfigError::Band { .. }
    ));
    assert!(matches!(err(EstimatorConfig { band_low_hz: 0.0, ..d() }), ConfigError::Band { .. }));
    assert!(matches!(
        err(EstimatorConfig { min_distance_m: 1.0, max_distance_m: 0.5, ..d() }),
        ConfigError::DistanceRange { .. }
    ));
    assert_eq!(
        err(EstimatorConfig { wall_direction: [0.0; 3], ..d() }),
        ConfigError::LookDirection
    );
    assert!(matches!(
        err(EstimatorConfig { max_compensation_gain_db: -1.0, ..d() }),
        ConfigError::CompensationGain { .. }
    ));
    assert_eq!(
        err(EstimatorConfig { detect_quality: 101, ..d() }),
        ConfigError::DetectQuality { got: 101 }
    );
    // boxcar of 64 frames of the 300 Hz - 10 kHz band does not fit the ring
    assert!(matches!(
        err(EstimatorConfig { averaging: Averaging::Boxcar, csd_frames: 64, ..d() }),
        ConfigError::BoxcarTooLong { .. }
    ));
    // an estimator built for 2048-sample frames refuses 4096
    assert_eq!(
        Estimator::<MicroFft, 2048>::new(
            EstimatorConfig::with_frame(44_100.0, 4096),
            &Geometry::paper_vehicle()
        )
        .expect_err("capacity"),
        ConfigError::Capacity { frame_len: 4096, capacity: 2048 }
    );
    let mut g = Geometry::paper_vehicle();
    g.propellers.clear();
    assert_eq!(
        Estimator::<MicroFft>::new(d(), &g).expect_err("geometry"),
        ConfigError::Geometry(GeometryError::NoPropellers)
    );
    g = Geometry::paper_vehicle();
    g.mics[1] = g.mics[0];
    assert_eq!(
        Estimator::<MicroFft>::new(d(), &g).expect_err("geometry"),
        ConfigError::Geometry(GeometryError::CoincidentMics)
    );
    // messages are one line and name the field
    let msg = ConfigError::FrameLen { got: 1000 }.to_string();
    assert!(msg.contains("frame_len") && !msg.contains('\n'), "{msg}");
}

#[test]
fn enums_parse_from_their_text() {
    assert_eq!(Method::from_str("beam"), Ok(Method::Beam));
    assert_eq!(Method::from_str("channel"), Ok(Method::Channel));
    assert_eq!(Extraction::from_str("paper"), Ok(Extraction::Paper));
    assert_eq!(Extraction::from_str("tracked"), Ok(Extraction::Tracked));
    assert_eq!(EstimatorConfig::default().extraction, Extraction::Tracked);
    assert_eq!(Steering::from_str("delay-and-sum"), Ok(Steering::DelayAndSum));
    assert_eq!(Weighting::from_str("phat"), Ok(Weighting::Phat));
    assert_eq!(SpectralWindow::from_str("hann"), Ok(SpectralWindow::Hann));
    assert_eq!(Averaging::from_str("boxcar"), Ok(Averaging::Boxcar));
    assert_eq!(PeakSignal::from_str("envelope"), Ok(PeakSignal::Envelope));
    let e = Method::from_str("sonar").expect_err("unknown");
    assert_eq!(e.to_string(), "expected one of beam|channel");
    for m in [Method::Beam, Method::Channel] {
        assert_eq!(Method::from_str(m.as_str()), Ok(m));
    }
}
