//! The estimator variants the evaluation compares: beam designs and weightings (every selectable
//! alternative of the dsp config, one factor at a time around the default plus the full
//! steering x weighting grid), and frame/averaging choices for the rate-and-window question.

use propsonar_dsp::{
    Averaging, DirectPath, EstimatorConfig, Extraction, Method, PeakSignal, SpectralWindow,
    Steering, Weighting,
};

use super::scenes::geometry;

/// The default beam/tracked configuration.
pub fn base() -> EstimatorConfig {
    EstimatorConfig {
        method: Method::Beam,
        extraction: Extraction::Tracked,
        ..EstimatorConfig::default()
    }
}

/// Beam design variants, labelled.
pub fn beam_designs() -> Vec<(String, EstimatorConfig)> {
    let mut v = Vec::new();
    for steering in [Steering::Differential, Steering::DelayAndSum] {
        for weighting in [Weighting::Trace, Weighting::Phat, Weighting::Scot] {
            v.push((
                format!("{steering}+{weighting}"),
                EstimatorConfig { steering, weighting, ..base() },
            ));
        }
    }
    for w in [SpectralWindow::Rectangular, SpectralWindow::Hann] {
        v.push((format!("window={w}"), EstimatorConfig { spectral_window: w, ..base() }));
    }
    for p in [PeakSignal::Envelope, PeakSignal::Quadrature] {
        v.push((format!("peak={p}"), EstimatorConfig { peak_signal: p, ..base() }));
    }
    v.push((
        "direct=exclude".into(),
        EstimatorConfig { direct_path: DirectPath::Exclude, ..base() },
    ));
    v.push((
        "look=propellers".into(),
        EstimatorConfig { propeller_direction: geometry().propeller_direction(), ..base() },
    ));
    v.push(("averaging=boxcar".into(), EstimatorConfig { averaging: Averaging::Boxcar, ..base() }));
    // The band's low edge: the pink ambient's echo owns the low bins (eval-band-low.md).
    for low_hz in [1000.0, 2000.0] {
        v.push((
            format!("band={}-{}kHz", low_hz / 1000.0, base().band_high_hz / 1000.0),
            EstimatorConfig { band_low_hz: low_hz, ..base() },
        ));
    }
    v.push((
        "compensation=10dB".into(),
        EstimatorConfig { max_compensation_gain_db: 10.0, ..base() },
    ));
    v
}

/// Frame length / average length / averaging choices for the rate-and-window table.
pub fn windows() -> Vec<(String, EstimatorConfig)> {
    let mut v = Vec::new();
    for (n, k, avg) in [
        (2048, 8, Averaging::Exponential),
        (2048, 6, Averaging::Exponential),
        (2048, 8, Averaging::Boxcar),
        (2048, 6, Averaging::Boxcar),
        (2048, 4, Averaging::Boxcar),
        (1024, 16, Averaging::Boxcar),
        (1024, 8, Averaging::Boxcar),
        (4096, 4, Averaging::Boxcar),
        (4096, 2, Averaging::Boxcar),
    ] {
        let c =
            EstimatorConfig { frame_len: n, hop_len: n, csd_frames: k, averaging: avg, ..base() };
        v.push((format!("N={n} x{k} {avg}"), c));
    }
    v
}

/// Estimate rate (Hz) of a config.
pub fn rate_hz(c: &EstimatorConfig) -> f64 {
    f64::from(c.sample_rate_hz) / c.hop_len.max(1) as f64
}

/// Age of the oldest audio in an estimate (s): the boxcar's span; for the exponential average the
/// span holding 95 % of the weight (alpha = 2 / (K + 1)).
pub fn window_s(c: &EstimatorConfig) -> f64 {
    let frame_s = c.frame_len as f64 / f64::from(c.sample_rate_hz);
    let hop_s = c.hop_len as f64 / f64::from(c.sample_rate_hz);
    let frames = match c.averaging {
        Averaging::Boxcar => c.csd_frames as f64,
        Averaging::Exponential => {
            let alpha = 2.0 / (c.csd_frames as f64 + 1.0);
            (0.05f64.ln() / (1.0 - alpha).ln()).ceil()
        }
    };
    frame_s + (frames - 1.0) * hop_s
}
