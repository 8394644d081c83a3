//! `propsonar simulate`: renders what the two mics hear near a wall (propsonar-sim) into a WAV,
//! with the ground truth in a `<name>.truth.csv` sidecar for `estimate --plot` and the eval.

use std::path::PathBuf;

use propsonar_sim::geometry_file::load_geometry;
use propsonar_sim::scene::{PropellerSound, Scene, DEFAULT_SAMPLE_RATE_HZ};
use propsonar_sim::wav::{write_wav, SampleFormat};
use propsonar_sim::{Motion, Simulator, VehicleGeometry};

use crate::cli::CliError;
use propsonar_eval::accuracy::conditions::{apply_noise_spec, parse_sound};
use propsonar_eval::accuracy::truth::{truth_path_for, Truth};

/// Samples rendered per block.
const BLOCK: usize = 4096;
/// Longest file `simulate` writes (s): an hour of stereo f32 is 1.3 GB.
const MAX_DURATION_S: f64 = 3600.0;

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
    /// Geometry TOML (DESIGN.md format); default: the paper's vehicle.
    #[arg(long)]
    pub geometry: Option<PathBuf>,
    /// Noise/condition spec: condition names (clean, snr20, snr10, snr0, ambient, floor, soft,
    /// mismatch, hard) and/or key=value items (snr, self, ambient, floor, ceiling, wall, shelf,
    /// mismatch, timing, actuator, order), comma-separated.
    #[arg(long, default_value = "snr20")]
    pub noise: String,
    /// Propeller sound: white, pink, propeller (synthetic) or recorded (shared/data/propeller-noise).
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

/// Runs `propsonar simulate`.
pub fn run(args: Args) -> Result<(), CliError> {
    if !(args.distance.is_finite() && args.distance > 0.0) {
        return Err(CliError::input(format!("--distance must be > 0 m, got {}", args.distance)));
    }
    if !(args.duration > 0.0 && args.duration <= MAX_DURATION_S) {
        return Err(CliError::input(format!(
            "--duration must be in (0, {MAX_DURATION_S}] s, got {}",
            args.duration
        )));
    }
    let geometry = match &args.geometry {
        Some(p) => load_geometry(p).map_err(CliError::input)?,
        None => VehicleGeometry::paper_vehicle(),
    };
    let sound: PropellerSound =
        parse_sound(&args.source).map_err(|e| CliError::input(format!("--source: {e}")))?;
    let scene = Scene::from_geometry(&geometry, f64::from(args.sample_rate), &sound);
    let scene = apply_noise_spec(scene, &args.noise).map_err(CliError::input)?;
    let motion = motion_from(&args)?;
    let front = scene.wall_distance_range_m.0;
    let mut sim = Simulator::new(scene, args.seed).map_err(CliError::input)?;

    let total = (args.duration * f64::from(args.sample_rate)).round() as usize;
    let mut channels = vec![Vec::with_capacity(total); sim.channels()];
    let mut block = vec![vec![0f32; BLOCK]; sim.channels()];
    let mut done = 0;
    while done < total {
        let n = BLOCK.min(total - done);
        for b in &mut block {
            b.resize(n, 0.0);
        }
        sim.render_block(&mut block, |t| motion.distance_m(t))
            .map_err(|e| CliError::Runtime(e.into()))?;
        for (c, b) in channels.iter_mut().zip(&block) {
            c.extend_from_slice(b);
        }
        done += n;
    }
    let peak = channels.iter().flatten().fold(0f32, |m, &v| m.max(v.abs()));
    if peak > 1.0 && args.format != SampleFormat::Float32 {
        tracing::warn!("peak {peak:.2} > full scale: integer samples are clipped");
    }
    write_wav(&args.out, args.sample_rate, &channels, args.format).map_err(CliError::input)?;
    let truth = Truth::sample(args.duration, |t| motion.distance_m(t).max(front));
    let truth_path = truth_path_for(&args.out);
    std::fs::write(&truth_path, truth.to_csv())
        .map_err(|e| CliError::input(format!("{}: {e}", truth_path.display())))?;
    tracing::info!(
        "wrote {} ({} ch, {:.1} s at {} Hz, {} paths) and {}",
        args.out.display(),
        channels.len(),
        args.duration,
        args.sample_rate,
        sim.path_count(),
        truth_path.display()
    );
    Ok(())
}
