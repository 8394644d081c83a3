//! The estimation pipeline `estimate` and `listen` share: their estimator flags (one clap struct,
//! flattened into both), audio blocks -> dsp `Framer` -> dsp `Estimator` -> timed estimates, and
//! the CSV / JSON-lines record writer. `time_s` of an estimate is the end of its frame.

use std::io::Write;
use std::path::{Path, PathBuf};

use propsonar_dsp::config::MAX_FRAME_LEN;
use propsonar_dsp::geometry_file::load_geometry;
use propsonar_dsp::{
    AdaptiveEstimator, ConfigError, Estimate, Estimator, EstimatorConfig, Extraction, FrameError,
    Framer, Geometry, Method, RustFft,
};

use crate::cli::CliError;

/// CSV header of the records (DESIGN.md contract).
pub const CSV_HEADER: &str = "time_s,distance_m,delay_s,quality";
/// Columns a microphone array (more than two mics, `--geometry` with 3..=8 `mics`) appends to
/// [`CSV_HEADER`]: the wall normal's azimuth (+ right) and elevation (+ up) in the body frame and
/// one standard deviation of each, in degrees (documented in README.md beside the CSV header).
pub const CSV_ANGLE_COLUMNS: &str =
    "azimuth_deg,elevation_deg,azimuth_sigma_deg,elevation_sigma_deg";

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Comma-separated values with the header `time_s,distance_m,delay_s,quality`.
    Csv,
    /// One JSON object per line (the CSV fields plus `detected` and `variance_m2`).
    Jsonl,
}

/// The estimator and output flags of `propsonar estimate` and `propsonar listen`.
#[derive(Debug, Clone, clap::Args)]
pub struct EstimatorArgs {
    /// Geometry TOML (DESIGN.md format); default: the paper's vehicle.
    #[arg(long)]
    pub geometry: Option<PathBuf>,
    /// Delay-series method.
    #[arg(long, value_parser = parse_method)]
    pub method: Option<Method>,
    /// Distance extraction: the paper's rule or the tracker.
    #[arg(long = "extract", value_parser = parse_extraction)]
    pub extraction: Option<Extraction>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Estimator config TOML (any EstimatorConfig field); the flags here override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Samples per frame (power of two, 512..=4096).
    #[arg(long)]
    pub frame_len: Option<usize>,
    /// Frames in the cross-spectral average.
    #[arg(long)]
    pub csd_frames: Option<usize>,
    /// Write the records here instead of stdout.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse().map_err(|e| format!("{e}"))
}

fn parse_extraction(s: &str) -> Result<Extraction, String> {
    s.parse().map_err(|e| format!("{e}"))
}

/// Loads the geometry file (or the paper's vehicle) as the estimator's geometry.
pub fn load_dsp_geometry(path: Option<&Path>) -> Result<Geometry, CliError> {
    let Some(p) = path else { return Ok(Geometry::paper_vehicle()) };
    let g = load_geometry(p).map_err(CliError::input)?;
    g.validate().map_err(|e| CliError::input(format!("geometry file {}: {e}", p.display())))?;
    Ok(g)
}

impl EstimatorArgs {
    /// The estimator config for audio at `sample_rate_hz` from the optional TOML and the flags,
    /// validated; `input` names the audio in the error.
    pub fn config(&self, sample_rate_hz: u32, input: &str) -> Result<EstimatorConfig, CliError> {
        let mut config = match &self.config {
            None => EstimatorConfig::default(),
            Some(p) => read_config_toml::<EstimatorConfig>(p)?,
        };
        config.sample_rate_hz = sample_rate_hz as f32;
        if let Some(m) = self.method {
            config.method = m;
        }
        if let Some(x) = self.extraction {
            config.extraction = x;
        }
        if let Some(n) = self.frame_len {
            config.frame_len = n;
            config.hop_len = n;
        }
        if let Some(c) = self.csd_frames {
            config.csd_frames = c;
        }
        if self.frame_len.is_none() && self.config.is_none() {
            config.hop_len = config.frame_len;
        }
        config.validate().map_err(|e| config_error(input, sample_rate_hz, e))?;
        Ok(config)
    }
}

/// `--config`'s TOML as `T` (unknown keys refused by T); one-line errors naming the file.
pub fn read_config_toml<T: serde::de::DeserializeOwned>(p: &Path) -> Result<T, CliError> {
    let text = std::fs::read_to_string(p)
        .map_err(|e| CliError::input(format!("config {}: {e}", p.display())))?;
    toml::from_str::<T>(&text).map_err(|e| {
        let msg = e.message().lines().next().unwrap_or("invalid TOML").to_string();
        CliError::input(format!("config {}: {msg}", p.display()))
    })
}

fn config_error(input: &str, sample_rate_hz: u32, e: ConfigError) -> CliError {
    match e {
        ConfigError::SampleRate { .. } => CliError::input(format!(
            "{input}: sample rate {sample_rate_hz} Hz cannot be used by the estimator ({e})"
        )),
        other => CliError::input(format!("estimator config: {other}")),
    }
}

/// One estimate and the time it became available: the end of its frame (s from the start).
#[derive(Debug, Clone, Copy)]
pub struct TimedEstimate {
    pub time_s: f64,
    pub estimate: Estimate,
    /// The wall normal, where the array measures it (more than two mics); None for a pair.
    pub angles: Option<WallAngles>,
}

/// The wall normal an array measured (body FRD), with the variance of each angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallAngles {
    /// + right (rad).
    pub azimuth_rad: f32,
    /// + up (rad).
    pub elevation_rad: f32,
    pub azimuth_var_rad2: f32,
    pub elevation_var_rad2: f32,
}

impl WallAngles {
    /// (azimuth, elevation, azimuth sigma, elevation sigma) in degrees, as the records print them.
    pub fn degrees(&self) -> [f64; 4] {
        let sigma = |v: f32| f64::from(v.max(0.0)).sqrt().to_degrees();
        [
            f64::from(self.azimuth_rad).to_degrees(),
            f64::from(self.elevation_rad).to_degrees(),
            sigma(self.azimuth_var_rad2),
            sigma(self.elevation_var_rad2),
        ]
    }
}

/// Audio blocks in, estimates out, frame by frame as hops complete.
#[derive(Debug)]
pub struct Pipeline {
    /// The plain estimator unless the config asks for adaptive averaging.
    estimator: Box<AdaptiveEstimator<RustFft>>,
    framer: Box<Framer<2, MAX_FRAME_LEN>>,
    frame_len: usize,
    hop: usize,
    sample_rate_hz: f64,
    /// Stream sample at which the framer's frame 0 starts (moves on after lost audio).
    base_sample: u64,
    /// Samples pushed since `base_sample`.
    pushed: u64,
    frames: usize,
    non_finite_frames: usize,
}

impl Pipeline {
    /// A pipeline for a validated `config` (see [`EstimatorArgs::config`]); `input` names the audio
    /// in errors.
    pub fn new(
        config: &EstimatorConfig,
        geometry: &Geometry,
        input: &str,
    ) -> Result<Self, CliError> {
        let estimator = AdaptiveEstimator::<RustFft>::new(config.clone(), geometry)
            .map(Box::new)
            .map_err(|e| config_error(input, config.sample_rate_hz as u32, e))?;
        let (frame_len, hop) = (config.frame_len, config.hop_len.max(1));
        Ok(Self {
            estimator,
            // validate() bounds frame_len to MAX_FRAME_LEN and hop_len to 1..=frame_len.
            framer: Box::new(Framer::clamped(frame_len, hop)),
            frame_len,
            hop,
            sample_rate_hz: f64::from(config.sample_rate_hz),
            base_sample: 0,
            pushed: 0,
            frames: 0,
            non_finite_frames: 0,
        })
    }

    /// Feeds one block (front and rear mic) and calls `on_estimate` with each estimate it
    /// completes and the estimator that made it (its delay series, its config). A frame with a NaN or infinite sample (a
    /// corrupt float input) is counted and skipped rather than poisoning the average.
    pub fn push(
        &mut self,
        front: &[f32],
        rear: &[f32],
        mut on_estimate: impl FnMut(&TimedEstimate, &Estimator<RustFft>),
    ) {
        let Self {
            estimator,
            framer,
            frame_len,
            hop,
            sample_rate_hz,
            base_sample,
            pushed,
            frames,
            non_finite_frames: non_finite,
        } = self;
        let mut k = framer.frames();
        framer.push_channels([front, rear], |[f, r]| {
            let start = *base_sample + (k * *hop) as u64;
            k += 1;
            *frames += 1;
            match estimator.process_frame(f, r) {
                Ok(estimate) => {
                    let time_s = (start + *frame_len as u64) as f64 / *sample_rate_hz;
                    on_estimate(
                        &TimedEstimate { time_s, estimate, angles: None },
                        estimator.output(),
                    );
                }
                Err(FrameError::NonFinite { .. } | FrameError::Length { .. }) => *non_finite += 1,
            }
        });
        *pushed += front.len().min(rear.len()) as u64;
    }

    /// `lost_samples` of audio went missing (a dropout, an overrun): the partial frame is dropped
    /// so no frame spans the gap, and the time base moves past it.
    pub fn skip(&mut self, lost_samples: u64) {
        self.base_sample += self.pushed + lost_samples;
        self.pushed = 0;
        self.framer.reset();
    }

    /// Frames processed (with or without an estimate).
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Frames refused for a NaN or infinite sample.
    pub fn non_finite_frames(&self) -> usize {
        self.non_finite_frames
    }

    /// Frames per second of audio.
    pub fn frame_rate_hz(&self) -> f64 {
        self.sample_rate_hz / self.hop as f64
    }

    /// The estimator (its config, its current delay series).
    pub fn estimator(&self) -> &Estimator<RustFft> {
        self.estimator.output()
    }
}

/// One JSONL record: the CSV fields (rounded as in the CSV) plus `detected` and `variance_m2`;
/// an array's records add the angle columns (absent for a pair, so its lines do not change).
#[derive(serde::Serialize)]
struct JsonRecord {
    time_s: f64,
    distance_m: f64,
    delay_s: f64,
    quality: u8,
    detected: bool,
    variance_m2: f32,
    #[serde(skip_serializing_if = "Option::is_none")]
    azimuth_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    elevation_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    azimuth_sigma_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    elevation_sigma_deg: Option<f64>,
}

/// Decimals of the angle columns (deg).
const ANGLE_DECIMALS: i32 = 2;

/// `v` rounded to `decimals` places (what the CSV prints).
fn rounded(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale
}

/// Writes estimate records (CSV with its header, or JSON lines) to `--output` or stdout.
pub struct RecordWriter {
    out: std::io::BufWriter<Box<dyn Write + Send>>,
    format: Format,
    /// Flush after every record (live runs: a reader sees each estimate when it is made).
    flush_each: bool,
    /// The header has the angle columns (an array): every CSV row has them too.
    angles: bool,
}

impl std::fmt::Debug for RecordWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordWriter").field("format", &self.format).finish_non_exhaustive()
    }
}

fn write_error(e: impl std::fmt::Display) -> CliError {
    CliError::Runtime(anyhow::anyhow!("writing estimates: {e}"))
}

impl RecordWriter {
    /// Opens `args.output` (bad input if it cannot be created) or stdout and writes the CSV header.
    pub fn create(args: &EstimatorArgs, flush_each: bool) -> Result<Self, CliError> {
        Self::create_with(args, flush_each, false)
    }

    /// As [`RecordWriter::create`]; `angles`: an array's records, with [`CSV_ANGLE_COLUMNS`].
    pub fn create_with(
        args: &EstimatorArgs,
        flush_each: bool,
        angles: bool,
    ) -> Result<Self, CliError> {
        let sink: Box<dyn Write + Send> = match &args.output {
            Some(p) => Box::new(
                std::fs::File::create(p)
                    .map_err(|e| CliError::input(format!("output {}: {e}", p.display())))?,
            ),
            None => Box::new(std::io::stdout()),
        };
        let mut out = std::io::BufWriter::with_capacity(1 << 16, sink);
        if args.format == Format::Csv {
            if angles {
                writeln!(out, "{CSV_HEADER},{CSV_ANGLE_COLUMNS}").map_err(write_error)?;
            } else {
                writeln!(out, "{CSV_HEADER}").map_err(write_error)?;
            }
        }
        let mut writer = Self { out, format: args.format, flush_each, angles };
        if flush_each {
            writer.out.flush().map_err(write_error)?;
        }
        Ok(writer)
    }

    /// Writes one record.
    pub fn write(&mut self, e: &TimedEstimate) -> Result<(), CliError> {
        let est = &e.estimate;
        // An array's rows always have the angle columns (NaN when an estimate has none).
        let angles = e.angles.map(|a| a.degrees()).or(self.angles.then_some([f64::NAN; 4]));
        match self.format {
            Format::Csv => {
                write!(
                    self.out,
                    "{:.6},{:.4},{:.7},{}",
                    e.time_s, est.distance_m, est.delay_s, est.quality
                )
                .map_err(write_error)?;
                if let Some([az, el, saz, sel]) = angles.filter(|_| self.angles) {
                    write!(self.out, ",{az:.2},{el:.2},{saz:.2},{sel:.2}").map_err(write_error)?;
                }
                writeln!(self.out).map_err(write_error)?;
            }
            Format::Jsonl => {
                let angle = |k: usize| {
                    angles
                        .map(|a| a[k])
                        .filter(|v| v.is_finite())
                        .map(|v| rounded(v, ANGLE_DECIMALS))
                };
                let record = JsonRecord {
                    time_s: rounded(e.time_s, 6),
                    distance_m: rounded(f64::from(est.distance_m), 4),
                    delay_s: rounded(f64::from(est.delay_s), 7),
                    quality: est.quality,
                    detected: est.detected,
                    variance_m2: est.variance_m2,
                    azimuth_deg: angle(0),
                    elevation_deg: angle(1),
                    azimuth_sigma_deg: angle(2),
                    elevation_sigma_deg: angle(3),
                };
                serde_json::to_writer(&mut self.out, &record).map_err(write_error)?;
                writeln!(self.out).map_err(write_error)?;
            }
        }
        if self.flush_each {
            self.out.flush().map_err(write_error)?;
        }
        Ok(())
    }

    /// Flushes what is buffered.
    pub fn finish(mut self) -> Result<(), CliError> {
        self.out.flush().map_err(write_error)
    }
}
