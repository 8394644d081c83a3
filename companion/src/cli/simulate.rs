//! `propsonar simulate`: renders what the two mics hear near a wall (propsonar-sim) block by block
//! straight into a WAV (any length in constant memory), with the ground truth in a
//! `<name>.truth.csv` sidecar for `estimate --plot` and the eval. A `--geometry` with 3..=8 mics
//! renders one channel per mic (the array `estimate` takes); `--wall-azimuth` /
//! `--wall-elevation` turn the wall's normal away from the body's x-axis.

use std::path::PathBuf;

use propsonar_audio::write::MAX_DATA_BYTES;
use propsonar_audio::{SampleFormat, WavWriter};
use propsonar_dsp::geometry_file::load_geometry;
use propsonar_sim::scene::{PropellerSound, Scene, DEFAULT_SAMPLE_RATE_HZ};
use propsonar_sim::{Motion, Simulator, VehicleGeometry};

use crate::cli::array::array_geometry;
use crate::cli::{progress_bar, show_progress, CliError};
use propsonar_eval::accuracy::conditions::{apply_noise_spec, parse_sound};
use propsonar_eval::accuracy::truth::{truth_path_for, Truth};
use propsonar_eval::array::geometries::vehicle;

/// Files longer than this (s of audio) show a progress bar when stderr is a terminal.
const PROGRESS_MIN_DURATION_S: f64 = 60.0;
/// Samples rendered per block.
const BLOCK: usize = 4096;
/// Longest file `simulate` writes (s): an hour of stereo f32 at 44.1 kHz is 1.3 GB.
const MAX_DURATION_S: f64 = 3600.0;
/// Farthest wall (m) `--distance` and `--to` accept: beyond is a typo.
const MAX_DISTANCE_M: f64 = 100.0;
/// Largest |--wall-azimuth| and |--wall-elevation| (deg): the wall's normal within a hemisphere.
const MAX_WALL_ANGLE_DEG: f64 = 90.0;
/// Sample rates accepted (Hz): from telephone-grade to well past any sound card.
const SAMPLE_RATE_RANGE_HZ: std::ops::RangeInclusive<u32> = 1_000..=1_000_000;

/// How the wall distance changes over the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MotionKind {
    /// Stay at `--distance`.
    Const,
    /// Move at constant speed from `--distance` to `--to` over the whole file.
    Ramp,
    /// Jump from `--distance` to `--to` at `--at` seconds.
    Step,
    /// Oscillate around `--distance` with amplitude `--to - --distance` and period `--period`.
    Sine,
}

/// Arguments of `propsonar simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Wall distance from the array centre (m), at the start.
    #[arg(long)]
    pub distance: f64,
    /// Length of the file (s).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Geometry TOML (DESIGN.md format, 2..=8 mics: one channel each); default: the paper's vehicle.
    #[arg(long)]
    pub geometry: Option<PathBuf>,
    /// Azimuth of the wall's normal in the body frame (deg, + right); 0: straight ahead.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub wall_azimuth: f64,
    /// Elevation of the wall's normal in the body frame (deg, + up).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub wall_elevation: f64,
    /// Noise/condition spec: condition names (clean, snr20, snr10, snr0, ambient, floor, soft,
    /// mismatch, hard) and/or key=value items (snr, self, ambient, floor, ceiling, wall, shelf,
    /// mismatch, timing, actuator, order), comma-separated.
    #[arg(long, default_value = "snr20")]
    pub noise: String,
    /// Propeller sound: white, pink, propeller (synthetic) or recorded (the crazyflie recordings
    /// built into the binary; see sim/data/propeller-noise).
    #[arg(long, default_value = "recorded")]
    pub source: String,
    /// Motion of the wall distance.
    #[arg(long, value_enum, default_value_t = MotionKind::Const)]
    pub motion: MotionKind,
    /// Second distance of ramp/step/sine motion (m).
    #[arg(long)]
    pub to: Option<f64>,
    /// Time of the step (s).
    #[arg(long, default_value_t = 5.0)]
    pub at: f64,
    /// Period of the sine motion (s).
    #[arg(long, default_value_t = 10.0)]
    pub period: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sample rate (Hz).
    #[arg(long, default_value_t = DEFAULT_SAMPLE_RATE_HZ as u32)]
    pub sample_rate: u32,
    /// Sample format: pcm16, pcm24 or f32.
    #[arg(long, default_value = "pcm16")]
    pub format: SampleFormat,
    /// Output WAV (the truth goes next to it as <name>.truth.csv).
    #[arg(long)]
    pub out: PathBuf,
}

/// The motion described by the arguments.
pub fn motion_from(args: &Args) -> Result<Motion, CliError> {
    let to =
        || args.to.ok_or_else(|| CliError::input("--to is needed for ramp, step and sine motion"));
    Ok(match args.motion {
        MotionKind::Const => Motion::Constant(args.distance),
        MotionKind::Ramp => {
            Motion::Ramp { from_m: args.distance, to_m: to()?, duration_s: args.duration }
        }
        MotionKind::Step => Motion::Step { from_m: args.distance, to_m: to()?, at_s: args.at },
        MotionKind::Sine => {
            if !args.period.is_finite() || args.period <= 0.0 {
                return Err(CliError::input("--period must be > 0"));
            }
            Motion::Sine {
                centre_m: args.distance,
                amplitude_m: to()? - args.distance,
                period_s: args.period,
            }
        }
    })
}

/// One-line range errors for every number the arguments hold (exit 2).
fn check_ranges(args: &Args) -> Result<(), CliError> {
    let distance = |flag: &str, v: f64| {
        if v.is_finite() && v > 0.0 && v <= MAX_DISTANCE_M {
            Ok(())
        } else {
            Err(CliError::input(format!("{flag} must be in (0, {MAX_DISTANCE_M}] m, got {v}")))
        }
    };
    distance("--distance", args.distance)?;
    if let Some(to) = args.to {
        distance("--to", to)?;
    }
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= MAX_DURATION_S) {
        return Err(CliError::input(format!(
            "--duration must be in (0, {MAX_DURATION_S}] s, got {}",
            args.duration
        )));
    }
    if !(args.at.is_finite() && (0.0..=MAX_DURATION_S).contains(&args.at)) {
        return Err(CliError::input(format!(
            "--at must be in [0, {MAX_DURATION_S}] s, got {}",
            args.at
        )));
    }
    if !(args.period.is_finite() && args.period > 0.0 && args.period <= MAX_DURATION_S) {
        return Err(CliError::input(format!(
            "--period must be in (0, {MAX_DURATION_S}] s, got {}",
            args.period
        )));
    }
    for (flag, v) in
        [("--wall-azimuth", args.wall_azimuth), ("--wall-elevation", args.wall_elevation)]
    {
        if !(v.is_finite() && v.abs() <= MAX_WALL_ANGLE_DEG) {
            return Err(CliError::input(format!(
                "{flag} must be in [-{MAX_WALL_ANGLE_DEG}, {MAX_WALL_ANGLE_DEG}] deg, got {v}"
            )));
        }
    }
    if !SAMPLE_RATE_RANGE_HZ.contains(&args.sample_rate) {
        return Err(CliError::input(format!(
            "--sample-rate must be in {}..={} Hz, got {}",
            SAMPLE_RATE_RANGE_HZ.start(),
            SAMPLE_RATE_RANGE_HZ.end(),
            args.sample_rate
        )));
    }
    Ok(())
}

/// Runs `propsonar simulate`.
pub fn run(args: Args) -> Result<(), CliError> {
    check_ranges(&args)?;
    let geometry = match (&args.geometry, array_geometry(args.geometry.as_deref())) {
        (_, Some(array)) => vehicle(&array),
        (Some(p), None) => VehicleGeometry::from(&load_geometry(p).map_err(CliError::input)?),
        (None, None) => VehicleGeometry::paper_vehicle(),
    };
    let sound: PropellerSound =
        parse_sound(&args.source).map_err(|e| CliError::input(format!("--source: {e}")))?;
    let scene = Scene::from_geometry(&geometry, f64::from(args.sample_rate), &sound);
    let mut scene = apply_noise_spec(scene, &args.noise).map_err(CliError::input)?;
    if args.wall_azimuth != 0.0 || args.wall_elevation != 0.0 {
        scene =
            scene.facing_wall_at(args.wall_azimuth.to_radians(), args.wall_elevation.to_radians());
    }
    let motion = motion_from(&args)?;
    let front = scene.wall_distance_range_m.0;
    let mut sim = Simulator::new(scene, args.seed).map_err(CliError::input)?;

    let total = (args.duration * f64::from(args.sample_rate)).round() as usize;
    let bytes = total as u64 * sim.channels() as u64 * args.format.bytes_per_sample();
    if bytes > MAX_DATA_BYTES {
        return Err(CliError::input(format!(
            "{:.1} s of {} channels at {} Hz in {:?} is {bytes} bytes, more than a WAV file holds \
             ({MAX_DATA_BYTES}); shorten --duration or lower --sample-rate",
            args.duration,
            sim.channels(),
            args.sample_rate,
            args.format
        )));
    }
    let mut wav = WavWriter::create(&args.out, args.sample_rate, sim.channels(), args.format)
        .map_err(CliError::input)?;
    let mut block = vec![vec![0f32; BLOCK]; sim.channels()];
    let mut peak = 0f32;
    let mut done = 0;
    let bar = (args.duration >= PROGRESS_MIN_DURATION_S).then(progress_bar).flatten();
    while done < total {
        let n = BLOCK.min(total - done);
        for b in &mut block {
            b.resize(n, 0.0);
        }
        sim.render_block(&mut block, |t| motion.distance_m(t))
            .map_err(|e| CliError::Runtime(e.into()))?;
        peak = block.iter().flatten().fold(peak, |m, &v| m.max(v.abs()));
        wav.write_block(&block).map_err(|e| CliError::Runtime(e.into()))?;
        done += n;
        show_progress(bar.as_ref(), done as f64 / total as f64, "");
    }
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    wav.finalize().map_err(|e| CliError::Runtime(e.into()))?;
    if peak > 1.0 && args.format != SampleFormat::Float32 {
        tracing::warn!("peak {peak:.2} > full scale: integer samples are clipped");
    }
    let truth = Truth::sample(args.duration, |t| motion.distance_m(t).max(front));
    let truth_path = truth_path_for(&args.out);
    std::fs::write(&truth_path, truth.to_csv())
        .map_err(|e| CliError::input(format!("{}: {e}", truth_path.display())))?;
    tracing::info!(
        "wrote {} ({} ch, {:.1} s at {} Hz, {} paths) and {}",
        args.out.display(),
        sim.channels(),
        args.duration,
        args.sample_rate,
        sim.path_count(),
        truth_path.display()
    );
    Ok(())
}
