//! `propsonar listen` with an array geometry (3..=8 mics): the input's first M channels (the
//! geometry's `mics` order) through the array pipeline (`cli::array`), records with the angle
//! columns, and per estimate the array sensor's frames (`array_telemetry`: PROPSONAR_RANGE with
//! the angle, the oriented DISTANCE_SENSOR, OBSTACLE_DISTANCE) on the links. No web view (its page
//! draws a pair's delay series). The array estimator runs below real time on one core today
//! (docs/results/bench-estimate.md): a live sound card falls behind; a pipe is read as fast as it
//! is estimated.

use propsonar_audio::live::{Chunk, LiveSource};
use propsonar_dialect::{DistanceSensorConfig, OrientationPolicy};
use propsonar_dsp::array::ArrayGeometry;

use super::array_telemetry::ArrayTelemetry;
use super::{next_chunk, Args, Checked, Outputs, Stats};
use crate::cli::array::{check_channels, ArrayPipeline};
use crate::cli::pipeline::RecordWriter;
use crate::cli::CliError;

/// Runs `listen` for `geometry` on an opened `source` (named `name`).
pub(super) fn run(
    args: &Args,
    checked: &Checked,
    specs: Vec<propsonar_router::link::LinkSpec>,
    mut source: Box<dyn LiveSource>,
    name: &str,
    geometry: &ArrayGeometry,
    distance: DistanceSensorConfig,
) -> Result<(), CliError> {
    let mics = geometry.mics.len();
    check_channels(name, source.channels(), mics)?;
    if args.web.is_some() {
        return Err(CliError::input("--web draws a two-mic delay series; not for an array"));
    }
    let config = args.estimator.array_config(source.sample_rate_hz())?;
    let mut pipeline = ArrayPipeline::new(config, geometry)?;
    let mut records = (!args.no_records)
        .then(|| RecordWriter::create_with(&args.estimator, true, true))
        .transpose()?;
    let distance = DistanceSensorConfig {
        min_distance_m: config.min_distance_m,
        max_distance_m: config.max_distance_m,
        ..distance
    };
    let mut telemetry = ArrayTelemetry::new(
        distance,
        args.sysid,
        args.compid,
        config.fan_azimuth_deg,
        OrientationPolicy::default(),
        u8::try_from(mics).unwrap_or(u8::MAX),
    );
    // The web view's rows are not drawn for an array: the pair's defaults size them.
    let outputs = Outputs::start(
        specs,
        None,
        name,
        &propsonar_dsp::EstimatorConfig::default(),
        &propsonar_dsp::Geometry::paper_vehicle(),
    )?;
    tracing::info!(
        "listening to {name}: {} ch at {} Hz, array of {mics} mics, frame {} samples",
        source.channels(),
        source.sample_rate_hz(),
        config.frame_len
    );
    let mut stats = Stats::default();
    let fs = f64::from(source.sample_rate_hz());
    let mut failure: Option<CliError> = None;
    while let Some(chunk) = next_chunk(source.as_mut(), &mut failure) {
        match chunk {
            Chunk::Audio(block) => {
                stats.frames_in += block[0].len() as u64;
                pipeline.push(block, |e| {
                    stats.estimates += 1;
                    if let Some(Err(err)) = records.as_mut().map(|w| w.write(e)) {
                        failure.get_or_insert(err);
                    }
                    telemetry.on_estimate(e, |f| outputs.send_frame(f, &mut stats));
                });
            }
            Chunk::Dropout(d) => {
                stats.count(d.kind, d.lost_frames);
                tracing::warn!("{name}: {}: {}", d.kind, d.detail);
                pipeline.skip(d.lost_frames);
            }
            Chunk::End => break,
        }
        let audio_s = stats.frames_in as f64 / fs;
        if failure.is_some()
            || outputs.stopped()
            || checked.duration_s.is_some_and(|d| audio_s >= d)
        {
            break;
        }
    }
    if let Some(Err(err)) = records.map(RecordWriter::finish) {
        failure.get_or_insert(err);
    }
    let audio_s = stats.frames_in as f64 / fs;
    eprintln!("{}", stats.summary(name, audio_s, pipeline.non_finite_frames()));
    outputs.stop();
    failure.map_or(Ok(()), Err)
}
