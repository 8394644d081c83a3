//! Runs the estimator over a recording frame by frame: the timed estimates, and optionally the
//! delay series of every frame for the heatmap. Shared by `propsonar estimate` and the evaluation.

use propsonar_dsp::{
    AdaptiveEstimator, ConfigError, Estimate, Estimator, EstimatorConfig, Framer, Geometry, RustFft,
};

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
    let mut stream = StreamingRun::new(config, geometry, heatmap_bins)?;
    let (n, hop) = (config.frame_len, config.hop_len.max(1));
    let len = front.len().min(rear.len());
    let frames = if len >= n { (len - n) / hop + 1 } else { 0 };
    stream.sink.run.estimates.reserve(frames);
    // Blocks of PROGRESS_FRAMES hops: progress is reported about every that many frames.
    for (f, r) in
        front[..len].chunks(PROGRESS_FRAMES * hop).zip(rear[..len].chunks(PROGRESS_FRAMES * hop))
    {
        progress(stream.frames_done());
        stream.push(f, r);
    }
    progress(stream.frames_done());
    Ok(stream.finish())
}

/// Frames between two `progress` calls of [`run_estimator`].
const PROGRESS_FRAMES: usize = 64;

/// Frames of at most this many samples (the estimator's largest) are assembled by the runs.
const MAX_FRAME: usize = propsonar_dsp::config::MAX_FRAME_LEN;

/// The run fed block by block (any block sizes, e.g. straight from a WAV stream): the dsp
/// [`Framer`] keeps only the samples the next frame needs, so memory stays constant over any file.
#[derive(Debug)]
pub struct StreamingRun {
    sink: FrameSink,
    framer: Box<Framer<2, MAX_FRAME>>,
}

impl StreamingRun {
    /// A run of `config` (see [`run_estimator`] for `heatmap_bins`).
    pub fn new(
        config: &EstimatorConfig,
        geometry: &Geometry,
        heatmap_bins: Option<usize>,
    ) -> Result<Self, ConfigError> {
        let sink = FrameSink::new(config, geometry, heatmap_bins)?;
        // The estimator accepted frame_len (<= MAX_FRAME) and hop_len (>= 1): the framer holds them.
        let framer = Box::new(Framer::clamped(config.frame_len, config.hop_len));
        Ok(Self { sink, framer })
    }

    /// Appends the next samples of both mics (equal lengths; a longer channel's extra samples
    /// are dropped) and runs every frame they complete.
    pub fn push(&mut self, front: &[f32], rear: &[f32]) {
        let sink = &mut self.sink;
        self.framer.push_channels([front, rear], |[f, r]| sink.process(f, r));
    }

    /// Frames run so far (including any refused for a non-finite sample).
    pub fn frames_done(&self) -> usize {
        self.framer.frames()
    }

    /// Everything the run gave (samples after the last whole frame are dropped).
    pub fn finish(self) -> EstimateRun {
        self.sink.finish()
    }
}

/// The estimator and what it has given so far.
#[derive(Debug)]
struct FrameSink {
    /// The plain estimator unless the config asks for adaptive averaging.
    estimator: Box<AdaptiveEstimator<RustFft>>,
    fs: f64,
    frame_len: usize,
    hop: usize,
    /// Frames given to `process` so far; frame k starts at sample k * hop.
    frames_seen: usize,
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
            estimator: AdaptiveEstimator::<RustFft>::new(config.clone(), geometry).map(Box::new)?,
            fs: f64::from(config.sample_rate_hz),
            frame_len: config.frame_len,
            hop: config.hop_len.max(1),
            frames_seen: 0,
            bins: heatmap_bins.map(|b| b.min(config.frame_len / 2)),
            rows: Vec::new(),
            run: EstimateRun::default(),
        })
    }

    /// The next frame (it starts at absolute sample `frames_seen * hop`).
    fn process(&mut self, front: &[f32], rear: &[f32]) {
        let start = self.frames_seen * self.hop;
        self.frames_seen += 1;
        // Frames are exactly frame_len long and finite samples come from a decoder; a non-finite
        // sample (a corrupt float WAV) is skipped rather than poisoning the average.
        let Ok(estimate) = self.estimator.process_frame(front, rear) else {
            return;
        };
        let time_s = (start + self.frame_len) as f64 / self.fs;
        self.run.estimates.push(TimedEstimate { time_s, estimate });
        if let Some(b) = self.bins {
            self.rows.push(
                self.estimator.output().delay_series()[..b].iter().map(|v| v.abs()).collect(),
            );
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
