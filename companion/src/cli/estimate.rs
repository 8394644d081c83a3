//! `propsonar estimate <WAV>`: wall distance per frame from a two-mic recording, as CSV
//! (`time_s,distance_m,delay_s,quality`) or JSON lines, optionally with the delay-time heatmap.
//!
//! `time_s` is the end of the frame an estimate comes from (when it becomes available).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use propsonar_dsp::{ConfigError, EstimatorConfig, Extraction, Geometry, Method};
use propsonar_sim::geometry_file::load_geometry;
use propsonar_sim::wav::WavStream;

use crate::cli::CliError;
use propsonar_eval::accuracy::run::{EstimateRun, StreamingRun};
use propsonar_eval::accuracy::truth::Truth;
use propsonar_eval::plot::heatmap::{draw_heatmap, Overlay};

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
    /// WAV with at least two channels: ch0 = front (wall side) mic, ch1 = rear mic.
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
    match path {
        None => Ok(Geometry::paper_vehicle()),
        Some(p) => {
            let g = load_geometry(p).map_err(CliError::input)?;
            let g = Geometry::try_from(&g)
                .map_err(|e| CliError::input(format!("geometry file {}: {e}", p.display())))?;
            g.validate()
                .map_err(|e| CliError::input(format!("geometry file {}: {e}", p.display())))?;
            Ok(g)
        }
    }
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

/// Runs `propsonar estimate`.
pub fn run(args: Args) -> Result<(), CliError> {
    let mut wav = WavStream::open(&args.wav).map_err(CliError::input)?;
    if wav.channels() < 2 {
        return Err(CliError::input(format!(
            "{}: {} channel; estimate needs 2 (ch0 = front/wall-side mic, ch1 = rear)",
            args.wav.display(),
            wav.channels()
        )));
    }
    if wav.channels() > 2 {
        tracing::warn!(
            "{}: {} channels, using ch0 (front) and ch1 (rear)",
            args.wav.display(),
            wav.channels()
        );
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
        (lag * config.sample_rate_hz).ceil() as usize + 1
    });
    let frames = wav.frames().saturating_sub(config.frame_len) / config.hop_len.max(1) + 1;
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
    let mut stream = StreamingRun::new(&config, &geometry, heatmap_bins)
        .map_err(|e| config_error(&args.wav, sample_rate_hz, e))?;
    let mut block = Vec::new();
    while wav.read_block(&mut block, READ_BLOCK_FRAMES).map_err(CliError::input)? > 0 {
        stream.push(&block[0], &block[1]);
        if let Some(b) = &bar {
            b.set_position(stream.frames_done() as u64);
        }
    }
    let run = stream.finish();
    if let Some(b) = bar {
        b.finish_and_clear();
    }

    write_records(&args, &run)?;
    if let Some(plot) = &args.plot {
        let heatmap = run.heatmap.clone().unwrap_or_default();
        let overlay = Overlay {
            estimates: run.delay_points(),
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
        draw_heatmap(plot, &title, &heatmap, &overlay).map_err(|e| CliError::Runtime(e.into()))?;
    }
    Ok(())
}

fn write_records(args: &Args, run: &EstimateRun) -> Result<(), CliError> {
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
            Format::Csv => writeln!(out, "{:.6},{:.4},{:.7},{}", e.time_s, est.distance_m, est.delay_s, est.quality),
            Format::Jsonl => writeln!(
                out,
                "{{\"time_s\":{:.6},\"distance_m\":{:.4},\"delay_s\":{:.7},\"quality\":{},\"detected\":{},\"variance_m2\":{:.6e}}}",
                e.time_s, est.distance_m, est.delay_s, est.quality, est.detected, est.variance_m2
            ),
        }
        .map_err(io)?;
    }
    out.flush().map_err(io)
}
