//! The paper's simulation figure (Fig. 4): beam cross-correlation vs channel autocorrelation
//! difference, raw and Hilbert envelope, for P0 only, P3 only and P0 + P3, in the paper's 2-D
//! geometry with white noise and no ambient noise.

use std::path::Path;

use propsonar_dsp::{EstimatorConfig, Geometry, Method};
use propsonar_sim::geometry::PAPER_2D_WALL_DISTANCE_M;
use propsonar_sim::{Motion, Scene, Simulator};
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

use super::run::new_estimator;
use crate::plot::charts::{draw_panels, Curve, Panel, PALETTE};
use crate::plot::PlotError;

/// Rendered length per case (s) and the warm-up left out of the average.
const DURATION_S: f64 = 4.0;
const WARMUP_S: f64 = 1.0;
/// Lags shown (ms).
const MAX_LAG_MS: f64 = 4.0;

/// One panel's numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperCase {
    /// "P0", "P3", "P0+P3".
    pub sources: &'static str,
    /// Beam or channel.
    pub method: Method,
    /// Expected echo lag of each source at the array centre (s).
    pub expected_lags_s: Vec<f64>,
    /// Lag of the envelope's maximum beyond the zero-lag region (s).
    pub peak_lag_s: f64,
    /// Envelope at that maximum.
    pub peak: f64,
    /// Peak over the median envelope between 0.3 and 4 ms.
    pub peak_to_median: f64,
    /// (lag_ms, raw) and (lag_ms, envelope) curves.
    pub raw: Vec<(f64, f64)>,
    /// Hilbert envelope.
    pub envelope: Vec<(f64, f64)>,
}

/// Magnitude of the analytic signal of `x` (FFT Hilbert transform).
pub fn hilbert_envelope(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let mut planner = FftPlanner::<f64>::new();
    let mut buf: Vec<Complex<f64>> = x.iter().map(|&v| Complex::new(v, 0.0)).collect();
    planner.plan_fft_forward(n).process(&mut buf);
    for (k, b) in buf.iter_mut().enumerate() {
        let h = if k == 0 || (n % 2 == 0 && k == n / 2) {
            1.0
        } else if k < n.div_ceil(2) {
            2.0
        } else {
            0.0
        };
        *b *= h;
    }
    planner.plan_fft_inverse(n).process(&mut buf);
    buf.iter().map(|c| c.norm() / n as f64).collect()
}

/// Runs the six cases.
pub fn run_paper_cases(seed: u64) -> Result<Vec<PaperCase>, String> {
    let mut cases = Vec::new();
    for (name, p0, p3) in [("P0", true, false), ("P3", false, true), ("P0+P3", true, true)] {
        let scene = Scene::paper_2d(p0, p3);
        let vehicle = scene.geometry();
        let geometry = Geometry::try_from(&vehicle).map_err(|e| e.to_string())?;
        let mut sim = Simulator::new(scene, seed).map_err(|e| e.to_string())?;
        let audio = sim
            .render(&Motion::Constant(PAPER_2D_WALL_DISTANCE_M), DURATION_S)
            .map_err(|e| e.to_string())?;
        let expected_lags_s: Vec<f64> = (0..vehicle.propellers.len())
            .map(|p| {
                (vehicle.echo_lag_s(p, 0, PAPER_2D_WALL_DISTANCE_M)
                    + vehicle.echo_lag_s(p, 1, PAPER_2D_WALL_DISTANCE_M))
                    / 2.0
            })
            .collect();
        for method in [Method::Beam, Method::Channel] {
            // The paper's figure is about the delay series: search from 1 cm so nothing is cut.
            let config =
                EstimatorConfig { method, min_distance_m: 0.01, ..EstimatorConfig::default() };
            let mut est = new_estimator(&config, &geometry).map_err(|e| e.to_string())?;
            let n = config.frame_len;
            let fs = f64::from(config.sample_rate_hz);
            let mut sum = vec![0f64; n / 2];
            let mut frames = 0;
            for start in (0..audio[0].len().saturating_sub(n)).step_by(n) {
                est.process_frame(&audio[0][start..start + n], &audio[1][start..start + n])
                    .map_err(|e| e.to_string())?;
                if (start + n) as f64 / fs >= WARMUP_S {
                    for (s, &v) in sum.iter_mut().zip(est.delay_series()) {
                        *s += f64::from(v);
                    }
                    frames += 1;
                }
            }
            let mean: Vec<f64> = sum.iter().map(|s| s / f64::from(frames.max(1))).collect();
            let env = hilbert_envelope(&mean);
            let lag_ms = |i: usize| i as f64 / fs * 1e3;
            let shown = ((MAX_LAG_MS / 1e3 * fs) as usize).min(mean.len());
            let from = (0.3e-3 * fs) as usize;
            let (peak_i, peak) =
                (from..shown)
                    .map(|i| (i, env[i]))
                    .fold((from, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            let mut bg: Vec<f64> = env[from..shown].to_vec();
            bg.sort_by(f64::total_cmp);
            let median = bg.get(bg.len() / 2).copied().unwrap_or(f64::NAN);
            cases.push(PaperCase {
                sources: name,
                method,
                expected_lags_s: expected_lags_s.clone(),
                peak_lag_s: peak_i as f64 / fs,
                peak,
                peak_to_median: peak / median,
                raw: (0..shown).map(|i| (lag_ms(i), mean[i])).collect(),
                envelope: (0..shown).map(|i| (lag_ms(i), env[i])).collect(),
            });
        }
    }
    Ok(cases)
}

/// Draws the 3 x 2 figure (rows: P0, P3, P0+P3; columns: beam, channel).
pub fn draw_paper_figure(path: &Path, cases: &[PaperCase]) -> Result<(), PlotError> {
    let grey = plotters::style::RGBColor(170, 170, 170);
    let panels: Vec<Panel> = cases
        .iter()
        .map(|c| {
            let color = if c.method == Method::Beam { PALETTE[0] } else { PALETTE[1] };
            // The zero-lag region dwarfs the echo: scale the y axis to the part beyond 0.3 ms.
            let top =
                c.envelope.iter().filter(|p| p.0 > 0.3).map(|p| p.1).fold(0.0, f64::max) * 1.15;
            Panel {
                title: format!(
                    "{} only, {}: echo peak {:.2e} ({:.1}x median)",
                    c.sources, c.method, c.peak, c.peak_to_median
                )
                .replace("P0+P3 only", "P0 + P3"),
                x_desc: "lag (ms)".into(),
                y_desc: "correlation".into(),
                x_range: (0.0, MAX_LAG_MS),
                y_range: Some((-top, top)),
                curves: vec![
                    Curve { label: "raw".into(), points: c.raw.clone(), color: grey, width: 1 },
                    Curve { label: "envelope".into(), points: c.envelope.clone(), color, width: 2 },
                ],
                markers_x: c.expected_lags_s.iter().map(|l| l * 1e3).collect(),
                markers_y: vec![],
            }
        })
        .collect();
    draw_panels(
        path,
        "Paper Fig. 4 reproduced: beam (left) vs channel (right), paper 2-D geometry, white noise; dashed = true echo lags",
        3,
        2,
        (700, 330),
        &panels,
    )
}
