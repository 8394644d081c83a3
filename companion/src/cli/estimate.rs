//! `propsonar estimate <WAV|->`: wall distance per frame from a two-mic recording, as CSV
//! (`time_s,distance_m,delay_s,quality`) or JSON lines, optionally with the delay-time heatmap.
//! The path (`cli::pipeline`, shared with `listen`): audio stream (propsonar-audio) -> dsp `Framer`
//! -> dsp `Estimator` -> record writer;
//! propsonar-eval only draws the `--plot`. `time_s` is the end of the frame an estimate comes from.
//! A `--geometry` with more than two mics runs the array estimator instead (`cli::array`) and
//! the records gain the wall normal's angle columns.

use std::io::IsTerminal;
use std::path::PathBuf;

use propsonar_audio::open_wav_input;

use crate::cli::array::{array_geometry, check_channels, ArrayPipeline};
use crate::cli::pipeline::{
    load_dsp_geometry, EstimatorArgs, Pipeline, RecordWriter, TimedEstimate,
};
use crate::cli::CliError;
use propsonar_eval::accuracy::truth::Truth;
use propsonar_eval::plot::heatmap::{draw_heatmap, DelayHeatmap, Overlay};

/// Frames of the WAV decoded per block (the file is streamed, never loaded whole).
const READ_BLOCK_FRAMES: usize = 16_384;
/// Files longer than this (s) get a progress bar when stderr is a terminal.
const PROGRESS_MIN_DURATION_S: f64 = 20.0;
/// The heatmap shows lags up to the echo of this much beyond the search range.
const HEATMAP_MARGIN_M: f32 = 0.1;

/// Arguments of `propsonar estimate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// WAV with at least two channels (ch0 = front/wall-side mic, ch1 = rear), or `-` for stdin;
    /// with an array geometry (3..=8 mics) one channel per mic in the geometry's `mics` order.
    pub wav: PathBuf,
    #[command(flatten)]
    pub estimator: EstimatorArgs,
    /// Also draw the delay-time heatmap with the estimates (and the truth of simulated files).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// What the run over the whole input gave.
#[derive(Debug, Default)]
struct Run {
    estimates: Vec<TimedEstimate>,
    /// |delay series| rows for `--plot`.
    heatmap: Option<DelayHeatmap>,
}

/// Runs `propsonar estimate`.
pub fn run(args: Args) -> Result<(), CliError> {
    let name = args.wav.display().to_string();
    let mut wav = open_wav_input(&args.wav).map_err(CliError::input)?;
    if let Some(geometry) = array_geometry(args.estimator.geometry.as_deref()) {
        return run_array(&args, &mut wav, &name, &geometry);
    }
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
    let geometry = load_dsp_geometry(args.estimator.geometry.as_deref())?;
    let config = args.estimator.config(sample_rate_hz, &name)?;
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
    let mut pipeline = Pipeline::new(&config, &geometry, &name)?;
    let fs = f64::from(sample_rate_hz);
    let mut run = Run::default();
    let mut rows = Vec::new();
    let mut block = Vec::new();
    while wav.read_block(&mut block, READ_BLOCK_FRAMES).map_err(CliError::input)? > 0 {
        pipeline.push(&block[0], &block[1], |e, estimator| {
            run.estimates.push(*e);
            if let Some(b) = heatmap_bins {
                rows.push(estimator.delay_series()[..b].iter().map(|v| v.abs()).collect());
            }
        });
        if let Some(b) = &bar {
            b.set_position(pipeline.frames() as u64);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    refuse_non_finite(&name, pipeline.non_finite_frames(), pipeline.frames(), &run.estimates)?;
    run.heatmap = heatmap_bins.map(|bins| DelayHeatmap {
        frame_times_s: run.estimates.iter().map(|e| e.time_s).collect(),
        sample_rate_hz: fs,
        bins,
        rows,
    });

    let mut writer = RecordWriter::create(&args.estimator, false)?;
    for e in &run.estimates {
        writer.write(e)?;
    }
    writer.finish()?;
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

/// Warns about frames refused for NaN or infinite samples; an error when no frame gave an estimate.
fn refuse_non_finite(
    name: &str,
    non_finite: usize,
    frames: usize,
    estimates: &[TimedEstimate],
) -> Result<(), CliError> {
    if non_finite > 0 {
        if estimates.is_empty() {
            return Err(CliError::input(format!(
                "{name}: all {frames} frames hold NaN or infinite samples; no estimate"
            )));
        }
        tracing::warn!(
            "{name}: {non_finite} of {frames} frames hold NaN or infinite samples and gave no estimate"
        );
    }
    Ok(())
}

/// `estimate` with an array geometry: one channel per mic, the angle columns in the records.
fn run_array(
    args: &Args,
    wav: &mut propsonar_audio::InputStream,
    name: &str,
    geometry: &propsonar_dsp::array::ArrayGeometry,
) -> Result<(), CliError> {
    let mics = geometry.mics.len();
    check_channels(name, wav.channels(), mics)?;
    if wav.channels() > mics {
        tracing::warn!("{name}: {} channels, using the first {mics}", wav.channels());
    }
    if args.plot.is_some() {
        return Err(CliError::input("--plot draws a two-mic delay series; not for an array"));
    }
    let config = args.estimator.array_config(wav.sample_rate_hz())?;
    let mut pipeline = ArrayPipeline::new(config, geometry)?;
    let mut estimates = Vec::new();
    let mut block = Vec::new();
    while wav.read_block(&mut block, READ_BLOCK_FRAMES).map_err(CliError::input)? > 0 {
        pipeline.push(&block, |e| estimates.push(*e));
    }
    refuse_non_finite(name, pipeline.non_finite_frames(), pipeline.frames(), &estimates)?;
    let mut writer = RecordWriter::create_with(&args.estimator, false, true)?;
    for e in &estimates {
        writer.write(e)?;
    }
    writer.finish()
}
