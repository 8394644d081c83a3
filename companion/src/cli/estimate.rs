//! `propsonar estimate <WAV|->`: wall distance per frame from a two-mic recording, as CSV
//! (`time_s,distance_m,delay_s,quality`) or JSON lines, optionally with the delay-time heatmap.
//! The path: audio stream (propsonar-audio) -> dsp `Framer` -> dsp `Estimator` -> writer;
//! propsonar-eval only draws the `--plot`. `time_s` is the end of the frame an estimate comes from.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use propsonar_audio::open_wav_input;
use propsonar_dsp::config::MAX_FRAME_LEN;
use propsonar_dsp::geometry_file::load_geometry;
use propsonar_dsp::{
    ConfigError, Estimate, Estimator, EstimatorConfig, Extraction, FrameError, Framer, Geometry,
    Method, RustFft,
};

use crate::cli::CliError;
use propsonar_eval::accuracy::truth::Truth;
use propsonar_eval::plot::heatmap::{draw_heatmap, DelayHeatmap, Overlay};

/// CSV header of the output (DESIGN.md contract).
pub const CSV_HEADER: &str = "time_s,distance_m,delay_s,quality";
/// Frames of the WAV decoded per block (the file is streamed, never loaded whole).
const READ_BLOCK_FRAMES: usize = 16_384;
/// Files longer than this (s) get a progress bar when stderr is a terminal.
const PROGRESS_MIN_DURATION_S: f64 = 20.0;
/// The heatmap shows lags up to the echo of this much beyond the search range.
const HEATMAP_MARGIN_M: f32 = 0.1;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Comma-separated values with the header `time_s,distance_m,delay_s,quality`.
    Csv,
    /// One JSON object per line (the CSV fields plus `detected` and `variance_m2`).
    Jsonl,
}

/// Arguments of `propsonar estimate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// WAV with at least two channels (ch0 = front/wall-side mic, ch1 = rear), or `-` for stdin.
    pub wav: PathBuf,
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
    /// Also draw the delay-time heatmap with the estimates (and the truth of simulated files).
    #[arg(long)]
    pub plot: Option<PathBuf>,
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

/// The estimator config for a file at `sample_rate_hz` from the optional TOML and the flags.
pub fn build_config(args: &Args, sample_rate_hz: u32) -> Result<EstimatorConfig, CliError> {
    let mut config = match &args.config {
        None => EstimatorConfig::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| CliError::input(format!("config {}: {e}", p.display())))?;
            toml::from_str::<EstimatorConfig>(&text).map_err(|e| {
                let msg = e.message().lines().next().unwrap_or("invalid TOML").to_string();
                CliError::input(format!("config {}: {msg}", p.display()))
            })?
        }
    };
    config.sample_rate_hz = sample_rate_hz as f32;
    if let Some(m) = args.method {
        config.method = m;
    }
    if let Some(x) = args.extraction {
        config.extraction = x;
    }
    if let Some(n) = args.frame_len {
        config.frame_len = n;
        config.hop_len = n;
    }
    if let Some(c) = args.csd_frames {
        config.csd_frames = c;
    }
    if args.frame_len.is_none() && args.config.is_none() {
        config.hop_len = config.frame_len;
    }
    Ok(config)
}

fn config_error(wav: &Path, sample_rate_hz: u32, e: ConfigError) -> CliError {
    match e {
        ConfigError::SampleRate { .. } => CliError::input(format!(
            "{}: sample rate {sample_rate_hz} Hz cannot be used by the estimator ({e})",
            wav.display()
        )),
        other => CliError::input(format!("estimator config: {other}")),
    }
}

/// One estimate and the time it became available: the end of its frame (s from the start).
#[derive(Debug, Clone, Copy)]
struct TimedEstimate {
    time_s: f64,
    estimate: Estimate,
}

/// What the run over the whole input gave.
#[derive(Debug, Default)]
struct Run {
    estimates: Vec<TimedEstimate>,
    /// Frames refused for a NaN or infinite sample.
    non_finite_frames: usize,
    frames: usize,
    /// |delay series| rows for `--plot`.
    heatmap: Option<DelayHeatmap>,
}

/// Runs `propsonar estimate`.
pub fn run(args: Args) -> Result<(), CliError> {
    let name = args.wav.display().to_string();
    let mut wav = open_wav_input(&args.wav).map_err(CliError::input)?;
    if wav.channels() < 2 {
        return Err(CliError::input(format!(
            "{name}: {} channel; estimate needs 2 (ch0 = front/wall-side mic, ch1 = rear)",
            wav.channels()
        )));
    }
    if wav.channels() > 2 {
        tracing::warn!("{name}: {} channels, using ch0 (front) and ch1 (rear)", wav.channels());
    }
    let sample_rate_hz = wav.sample_rate_hz();
    let geometry = load_dsp_geometry(args.geometry.as_deref())?;
    let config = build_config(&args, sample_rate_hz)?;
    config.validate().map_err(|e| config_error(&args.wav, sample_rate_hz, e))?;
    let truth = match &args.plot {
        Some(_) => Truth::load_for(&args.wav).map_err(CliError::input)?,
        None => None,
    };

    let heatmap_bins = args.plot.as_ref().map(|_| {
        let lag = geometry.echo_delay_s(config.max_distance_m + HEATMAP_MARGIN_M);
        ((lag * config.sample_rate_hz).ceil() as usize + 1).min(config.frame_len / 2)
    });
    let (n, hop) = (config.frame_len, config.hop_len.max(1));
    let frames = wav.frames().saturating_sub(n) / hop + 1;
    let bar = (std::io::stderr().is_terminal() && wav.duration_s() > PROGRESS_MIN_DURATION_S).then(
        || {
            let bar = indicatif::ProgressBar::new(frames as u64);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {eta}")
            {
                bar.set_style(style);
            }
            bar
        },
    );
    let mut estimator = Estimator::<RustFft>::new(config.clone(), &geometry)
        .map(Box::new)
        .map_err(|e| config_error(&args.wav, sample_rate_hz, e))?;
    // validate() bounds frame_len to MAX_FRAME_LEN and hop_len to 1..=frame_len.
    let mut framer = Box::new(Framer::<2, MAX_FRAME_LEN>::clamped(n, hop));
    let fs = f64::from(sample_rate_hz);
    let mut run = Run::default();
    let mut rows = Vec::new();
    let mut block = Vec::new();
    while wav.read_block(&mut block, READ_BLOCK_FRAMES).map_err(CliError::input)? > 0 {
        framer.push_channels([&block[0], &block[1]], |[front, rear]| {
            let start = run.frames * hop;
            run.frames += 1;
            match estimator.process_frame(front, rear) {
                Ok(estimate) => {
                    let time_s = (start + n) as f64 / fs;
                    run.estimates.push(TimedEstimate { time_s, estimate });
                    if let Some(b) = heatmap_bins {
                        rows.push(estimator.delay_series()[..b].iter().map(|v| v.abs()).collect());
                    }
                }
                // Frames are exactly frame_len long; a non-finite sample (a corrupt float WAV)
                // is counted and skipped rather than poisoning the average.
                Err(FrameError::NonFinite { .. } | FrameError::Length { .. }) => {
                    run.non_finite_frames += 1;
                }
            }
        });
        if let Some(b) = &bar {
            b.set_position(run.frames as u64);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if run.non_finite_frames > 0 {
        if run.estimates.is_empty() {
            return Err(CliError::input(format!(
                "{name}: all {} frames hold NaN or infinite samples; no estimate",
                run.frames
            )));
        }
        tracing::warn!(
            "{name}: {} of {} frames hold NaN or infinite samples and gave no estimate",
            run.non_finite_frames,
            run.frames
        );
    }
    run.heatmap = heatmap_bins.map(|bins| DelayHeatmap {
        frame_times_s: run.estimates.iter().map(|e| e.time_s).collect(),
        sample_rate_hz: fs,
        bins,
        rows,
    });

    write_records(&args, &run)?;
    if let Some(plot) = &args.plot {
        let overlay = Overlay {
            estimates: run
                .estimates
                .iter()
                .map(|e| (e.time_s, f64::from(e.estimate.delay_s)))
                .collect(),
            truth: truth
                .map(|t| {
                    t.points
                        .iter()
                        .map(|&(ts, d)| (ts, f64::from(geometry.echo_delay_s(d as f32))))
                        .collect()
                })
                .unwrap_or_default(),
            min_lag_s: f64::from(geometry.echo_delay_s(config.min_distance_m)),
        };
        let name =
            args.wav.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let title = format!("{name}: {} / {} delay series", config.method, config.extraction);
        let heatmap = run.heatmap.unwrap_or_default();
        draw_heatmap(plot, &title, &heatmap, &overlay).map_err(|e| CliError::Runtime(e.into()))?;
    }
    Ok(())
}

/// One JSONL record: the CSV fields (rounded as in the CSV) plus `detected` and `variance_m2`.
#[derive(serde::Serialize)]
struct JsonRecord {
    time_s: f64,
    distance_m: f64,
    delay_s: f64,
    quality: u8,
    detected: bool,
    variance_m2: f32,
}

/// `v` rounded to `decimals` places (what the CSV prints).
fn rounded(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale
}

fn write_records(args: &Args, run: &Run) -> Result<(), CliError> {
    let sink: Box<dyn Write> = match &args.output {
        Some(p) => Box::new(
            std::fs::File::create(p)
                .map_err(|e| CliError::input(format!("output {}: {e}", p.display())))?,
        ),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut out = std::io::BufWriter::with_capacity(1 << 16, sink);
    let io = |e: std::io::Error| CliError::Runtime(anyhow::anyhow!("writing estimates: {e}"));
    if args.format == Format::Csv {
        writeln!(out, "{CSV_HEADER}").map_err(io)?;
    }
    for e in &run.estimates {
        let est = &e.estimate;
        match args.format {
            Format::Csv => writeln!(
                out,
                "{:.6},{:.4},{:.7},{}",
                e.time_s, est.distance_m, est.delay_s, est.quality
            )
            .map_err(io)?,
            Format::Jsonl => {
                let record = JsonRecord {
                    time_s: rounded(e.time_s, 6),
                    distance_m: rounded(f64::from(est.distance_m), 4),
                    delay_s: rounded(f64::from(est.delay_s), 7),
                    quality: est.quality,
                    detected: est.detected,
                    variance_m2: est.variance_m2,
                };
                serde_json::to_writer(&mut out, &record)
                    .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing estimates: {e}")))?;
                writeln!(out).map_err(io)?;
            }
        }
    }
    out.flush().map_err(io)
}
