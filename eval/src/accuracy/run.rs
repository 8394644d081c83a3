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
    let mut sink = FrameSink::new(config, geometry, heatmap_bins)?;
    let n = config.frame_len;
    let hop = config.hop_len.max(1);
    let len = front.len().min(rear.len());
    let frames = if len >= n { (len - n) / hop + 1 } else { 0 };
    sink.run.estimates.reserve(frames);
    for i in 0..frames {
        let start = i * hop;
        sink.process(&front[start..start + n], &rear[start..start + n], start);
        if i % 64 == 0 {
            progress(i);
        }
    }
    progress(frames);
    Ok(sink.finish())
}

/// The same run fed block by block (any block sizes, e.g. straight from a [`WavStream`]): keeps
/// only the samples the next frame needs, so memory stays constant over any file length.
///
/// [`WavStream`]: propsonar_sim::wav::WavStream
#[derive(Debug)]
pub struct StreamingRun {
    sink: FrameSink,
    hop: usize,
    /// Unconsumed samples; `front[0]` and `rear[0]` are absolute sample `buffer_start`.
    front: Vec<f32>,
    rear: Vec<f32>,
    buffer_start: usize,
    /// Absolute sample index where the next frame starts.
    next_start: usize,
}

impl StreamingRun {
    /// A run of `config` (see [`run_estimator`] for `heatmap_bins`).
    pub fn new(
        config: &EstimatorConfig,
        geometry: &Geometry,
        heatmap_bins: Option<usize>,
    ) -> Result<Self, ConfigError> {
        Ok(Self {
            sink: FrameSink::new(config, geometry, heatmap_bins)?,
            hop: config.hop_len.max(1),
            front: Vec::new(),
            rear: Vec::new(),
            buffer_start: 0,
            next_start: 0,
        })
    }

    /// Appends the next samples of both mics (a longer channel's extra samples wait for the
    /// other's) and runs every frame they complete.
    pub fn push(&mut self, front: &[f32], rear: &[f32]) {
        self.front.extend_from_slice(front);
        self.rear.extend_from_slice(rear);
        let available = self.front.len().min(self.rear.len());
        let n = self.sink.frame_len;
        while self.next_start + n <= self.buffer_start + available {
            let at = self.next_start - self.buffer_start;
            self.sink.process(&self.front[at..at + n], &self.rear[at..at + n], self.next_start);
            self.next_start += self.hop;
        }
        let consumed = (self.next_start - self.buffer_start).min(available);
        self.front.drain(..consumed);
        self.rear.drain(..consumed);
        self.buffer_start += consumed;
    }

    /// Frames run so far (including any refused for a non-finite sample).
    pub fn frames_done(&self) -> usize {
        self.next_start / self.hop
    }

    /// Everything the run gave (samples after the last whole frame are dropped).
    pub fn finish(self) -> EstimateRun {
        self.sink.finish()
    }
}

/// The estimator and what it has given so far.
#[derive(Debug)]
struct FrameSink {
    estimator: Box<Estimator<RustFft>>,
    fs: f64,
    frame_len: usize,
    bins: Option<usize>,
    rows: Vec<Vec<f32>>,
    run: EstimateRun,
}

impl FrameSink {
    fn new(
        config: &EstimatorConfig,
        geometry: &Geometry,
        heatmap_bins: Option<usize>,
    ) -> Result<Self, ConfigError> {
        Ok(Self {
            estimator: new_estimator(config, geometry)?,
            fs: f64::from(config.sample_rate_hz),
            frame_len: config.frame_len,
            bins: heatmap_bins.map(|b| b.min(config.frame_len / 2)),
            rows: Vec::new(),
            run: EstimateRun::default(),
        })
    }

    /// One frame starting at absolute sample `start`.
    fn process(&mut self, front: &[f32], rear: &[f32], start: usize) {
        // Frames are exactly frame_len long and finite samples come from a decoder; a non-finite
        // sample (a corrupt float WAV) is skipped rather than poisoning the average.
        let Ok(estimate) = self.estimator.process_frame(front, rear) else {
            return;
        };
        let time_s = (start + self.frame_len) as f64 / self.fs;
        self.run.estimates.push(TimedEstimate { time_s, estimate });
        if let Some(b) = self.bins {
            self.rows.push(self.estimator.delay_series()[..b].iter().map(|v| v.abs()).collect());
        }
    }

    fn finish(mut self) -> EstimateRun {
        if let Some(b) = self.bins {
            let times = self.run.estimates.iter().map(|e| e.time_s).collect();
            self.run.heatmap = Some(DelayHeatmap {
                frame_times_s: times,
                sample_rate_hz: self.fs,
                bins: b,
                rows: self.rows,
            });
        }
        self.run
    }
}
