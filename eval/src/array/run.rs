//! One array scene: a shipped geometry with a propeller sound under a named condition, the main
//! wall turned to a normal at (azimuth, elevation) and held at a distance; rendered by the
//! simulator and run frame by frame through the array estimator. Scored as distance errors and
//! angles between the estimated and the true normal.

use propsonar_dsp::array::{ArrayConfig, ArrayEstimate, ArrayEstimator, ArrayGeometry};
use propsonar_dsp::RustFft;
use propsonar_sim::orientation::direction;
use propsonar_sim::scene::DEFAULT_SAMPLE_RATE_HZ;
use propsonar_sim::{Motion, Scene, Simulator};

use super::geometries::{load, vehicle};
use crate::accuracy::conditions::{apply_noise_spec, condition_spec};
use crate::accuracy::scenes::sound;

/// The boxed estimator every array run uses (frames to 4096, bands to 1024 bins).
pub type Estimator = ArrayEstimator<RustFft, 4096, 1024>;

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayScene {
    /// Shipped geometry name.
    pub geometry: &'static str,
    /// Propeller sound name (white, propeller, recorded).
    pub source: &'static str,
    /// Condition name (or "clean").
    pub condition: &'static str,
    /// Wall distance from the array centre along its normal (m).
    pub distance_m: f64,
    /// The wall normal's azimuth and elevation in the body frame (deg).
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    /// Rendered length (s).
    pub duration_s: f64,
    /// Simulator seed.
    pub seed: u64,
}

impl ArrayScene {
    /// Recorded propellers at 20 dB, the wall at `distance_m` with its normal turned
    /// `azimuth_deg` right (elevation 0): the scene of the CLI's array tests.
    pub fn turned(
        geometry: &'static str,
        distance_m: f64,
        azimuth_deg: f64,
        duration_s: f64,
        seed: u64,
    ) -> Self {
        Self {
            geometry,
            source: "recorded",
            condition: "snr20",
            distance_m,
            azimuth_deg,
            elevation_deg: 0.0,
            duration_s,
            seed,
        }
    }

    /// The true wall normal (body FRD unit vector).
    pub fn normal(&self) -> [f64; 3] {
        direction(self.azimuth_deg.to_radians(), self.elevation_deg.to_radians())
    }
}

/// Renders the scene: one channel per mic of the geometry, and the geometry.
pub fn render(spec: &ArrayScene) -> Result<(Vec<Vec<f32>>, ArrayGeometry), String> {
    let geometry = load(spec.geometry)?;
    let base =
        Scene::from_geometry(&vehicle(&geometry), DEFAULT_SAMPLE_RATE_HZ, &sound(spec.source));
    let noise = condition_spec(spec.condition)
        .ok_or_else(|| format!("unknown condition {}", spec.condition))?;
    let scene = apply_noise_spec(base, noise)?
        .facing_wall_at(spec.azimuth_deg.to_radians(), spec.elevation_deg.to_radians());
    let mut sim = Simulator::new(scene, spec.seed).map_err(|e| e.to_string())?;
    let audio = sim
        .render(&Motion::Constant(spec.distance_m), spec.duration_s)
        .map_err(|e| e.to_string())?;
    Ok((audio, geometry))
}

/// Stack of the thread that builds an estimator: its ~1 MB state is assembled on the stack
/// before it is boxed.
const BUILD_STACK_BYTES: usize = 32 << 20;

/// A boxed estimator for `geometry` (built on a thread with a large stack).
pub fn estimator(config: ArrayConfig, geometry: &ArrayGeometry) -> Result<Box<Estimator>, String> {
    let geometry = geometry.clone();
    std::thread::Builder::new()
        .stack_size(BUILD_STACK_BYTES)
        .spawn(move || Estimator::new(config, &geometry).map(Box::new).map_err(|e| e.to_string()))
        .map_err(|e| e.to_string())?
        .join()
        .map_err(|_| "the estimator's build thread panicked".to_string())?
}

/// Runs `estimator` over non-overlapping frames of `audio`: (end time of the frame in s, estimate).
pub fn run_frames(estimator: &mut Estimator, audio: &[Vec<f32>]) -> Vec<(f64, ArrayEstimate)> {
    let n = estimator.config().frame_len;
    let fs = f64::from(estimator.config().sample_rate_hz);
    let len = audio.iter().map(Vec::len).min().unwrap_or(0);
    let mut out = Vec::new();
    for f in 0..len / n {
        let frames: Vec<&[f32]> = audio.iter().map(|ch| &ch[f * n..(f + 1) * n]).collect();
        // Rendered audio is finite and every channel has the frame: refusals cannot happen.
        if let Ok(e) = estimator.process_frame(&frames) {
            out.push((((f + 1) * n) as f64 / fs, e));
        }
    }
    out
}

/// Angle between an estimated normal and the true one (deg).
pub fn angle_error_deg(estimated: [f32; 3], truth: [f64; 3]) -> f64 {
    let e = estimated.map(f64::from);
    let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt().max(f64::MIN_POSITIVE);
    let cos = (e[0] * truth[0] + e[1] * truth[1] + e[2] * truth[2]) / norm;
    cos.clamp(-1.0, 1.0).acos().to_degrees()
}

/// Azimuth error only (deg, wrapped to +-180): what a horizontal plane array measures.
pub fn azimuth_error_deg(estimate: &ArrayEstimate, truth_deg: f64) -> f64 {
    let d = f64::from(estimate.azimuth_rad).to_degrees() - truth_deg;
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Scored errors of one scene after `settle_s`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneErrors {
    /// Signed distance errors (m).
    pub distance_m: Vec<f64>,
    /// Azimuth errors (deg).
    pub azimuth_deg: Vec<f64>,
    /// Angles between estimated and true normal (deg).
    pub normal_deg: Vec<f64>,
}

/// Renders and runs `spec` with `config`, scoring every estimate from `settle_s` on.
pub fn score(spec: &ArrayScene, config: ArrayConfig, settle_s: f64) -> Result<SceneErrors, String> {
    let (audio, geometry) = render(spec)?;
    let mut est = estimator(config, &geometry)?;
    let truth = spec.normal();
    let mut errors = SceneErrors::default();
    for (t, e) in run_frames(&mut est, &audio) {
        if t < settle_s {
            continue;
        }
        errors.distance_m.push(f64::from(e.distance_m) - spec.distance_m);
        errors.azimuth_deg.push(azimuth_error_deg(&e, spec.azimuth_deg));
        errors.normal_deg.push(angle_error_deg(e.normal, truth));
    }
    Ok(errors)
}

/// Root mean square of `v` (NaN when empty).
pub fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}
