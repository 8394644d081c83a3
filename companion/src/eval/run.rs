//! Runs the estimator over a recording frame by frame: the timed estimates, and optionally the
//! delay series of every frame for the heatmap. Shared by `propsonar estimate` and the evaluation.

use propsonar_dsp::{ConfigError, Estimate, Estimator, EstimatorConfig, Geometry, RustFft};

use crate::plot::heatmap::DelayHeatmap;

/// One estimate and the time it became available: the end of its frame, in seconds from the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedEstimate {
    /// End of the frame the estimate was computed from (s).
    pub time_s: f64,
    /// What the estimator said.
    pub estimate: Estimate,
}

/// Everything one pass of the estimator over a recording gives.
#[derive(Debug, Clone, Default)]
pub struct EstimateRun {
    /// One per frame.
    pub estimates: Vec<TimedEstimate>,
    /// |delay series| per frame, when asked for.
    pub heatmap: Option<DelayHeatmap>,
}

impl EstimateRun {
    /// (time_s, delay_s) of every estimate, for the heatmap overlay.
    pub fn delay_points(&self) -> Vec<(f64, f64)> {
        self.estimates.iter().map(|e| (e.time_s, f64::from(e.estimate.delay_s))).collect()
    }
}

/// Boxed estimator with the rustfft backend (its fixed state is ~230 kB: keep it off the stack).
pub fn new_estimator(
    config: &EstimatorConfig,
    geometry: &Geometry,
) -> Result<Box<Estimator<RustFft>>, ConfigError> {
    Estimator::<RustFft>::new(config.clone(), geometry).map(Box::new)
}

/// Runs `config` over `front`/`rear` (hop = `config.hop_len`). With `heatmap_bins = Some(n)` the
/// first `n` lags of every frame's delay series are kept. `progress(frames_done)` is called as it goes.
pub fn run_estimator(
    front: &[f32],
    rear: &[f32],
    config: &EstimatorConfig,
    geometry: &Geometry,
    heatmap_bins: Option<usize>,
    mut progress: impl FnMut(usize),
) -> Result<EstimateRun, ConfigError> {
    let mut estimator = new_estimator(config, geometry)?;
    let n = config.frame_len;
    let hop = config.hop_len.max(1);
    let fs = f64::from(config.sample_rate_hz);
    let len = front.len().min(rear.len());
    let frames = if len >= n { (len - n) / hop + 1 } else { 0 };
    let mut run = EstimateRun { estimates: Vec::with_capacity(frames), heatmap: None };
    let bins = heatmap_bins.map(|b| b.min(n / 2));
    let mut rows: Vec<Vec<f32>> = Vec::new();
    for i in 0..frames {
        let start = i * hop;
        // Frames are exactly frame_len long and finite samples come from a decoder; a non-finite
        // sample (a corrupt float WAV) is skipped rather than poisoning the average.
        let Ok(estimate) =
            estimator.process_frame(&front[start..start + n], &rear[start..start + n])
        else {
            continue;
        };
        run.estimates.push(TimedEstimate { time_s: (start + n) as f64 / fs, estimate });
        if let Some(b) = bins {
            rows.push(estimator.delay_series()[..b].iter().map(|v| v.abs()).collect());
        }
        if i % 64 == 0 {
            progress(i);
        }
    }
    progress(frames);
    if let Some(b) = bins {
        let times = run.estimates.iter().map(|e| e.time_s).collect();
        run.heatmap =
            Some(DelayHeatmap { frame_times_s: times, sample_rate_hz: fs, bins: b, rows });
    }
    Ok(run)
}
