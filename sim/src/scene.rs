//! The scene description: microphones, propeller sources, reflecting planes, ambient and
//! actuator noise, self-noise; plus the presets (the paper's vehicle and its 2-D simulation).
//!
//! Frames: body FRD (origin array centre) for everything on the vehicle; the *wall frame* for
//! everything fixed in the room: same axes, origin on the main wall straight ahead of the array, so
//! the wall is the plane x = 0 and the array centre is at (-d(t), 0, 0).

use crate::data::{propeller_noise_file, CRAZYFLIE_MOTOR_FILES};
use crate::geometry::VehicleGeometry;
use crate::propeller::PropellerParams;
use crate::signal::SignalModel;

/// Sample rate of the presets (the paper's Teensy audio rate and the estimator's default).
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 44_100.0;
/// RMS of the propellers' direct sound at mic 0 in the presets: -20 dBFS leaves headroom for the
/// echo, ambient noise and Gaussian peaks in a 16-bit file.
pub const DEFAULT_OUTPUT_RMS: f64 = 0.1;
/// Spacing of the start offsets of recorded sources (s), so no two propellers play the same segment.
pub const RECORDING_SEGMENT_SPACING_S: f64 = 1.1;

/// One microphone: position and imperfections.
#[derive(Debug, Clone, PartialEq)]
pub struct Mic {
    /// Position in the body frame (m).
    pub position_m: [f64; 3],
    /// Gain error in dB (mismatch between mics).
    pub gain_db: f64,
    /// Sampling-time error in seconds: positive = this channel lags.
    pub timing_offset_s: f64,
}

/// A source mounted on the vehicle (a propeller).
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// Position in the body frame (m).
    pub position_m: [f64; 3],
    /// What it emits.
    pub signal: SignalModel,
    /// RMS amplitude at 1 m (before [`Scene::output_rms`] scaling).
    pub level: f64,
}

/// A noise source fixed in the room (correlated across mics, reflected by the planes like any source).
#[derive(Debug, Clone, PartialEq)]
pub struct AmbientSource {
    /// Position in the wall frame (m): x < 0 is in the room.
    pub position_m: [f64; 3],
    /// What it emits.
    pub signal: SignalModel,
    /// Direct-path power at the array centre, dB re the propellers' direct power at mic 0, with
    /// the wall at [`Scene::reference_wall_distance_m`].
    pub level_db: f64,
}

/// Noise colour for self-noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseColor {
    /// Flat spectrum.
    White,
    /// 1/f spectrum.
    Pink,
}

/// Independent noise in each microphone (electronics, wind on the capsule).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfNoise {
    /// Colour.
    pub color: NoiseColor,
    /// Ratio of the propellers' direct-path power at that mic to the noise power, dB.
    pub snr_db: f64,
}

/// Noise of the arm actuators / airframe that grows with the vehicle's speed (the paper's
/// "vicious cycle": more motion, more noise): amplitude proportional to the smoothed speed.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorNoise {
    /// Position in the body frame (m).
    pub position_m: [f64; 3],
    /// What it emits.
    pub signal: SignalModel,
    /// Power at the array centre at `reference_speed_m_s`, dB re the propellers' direct power at mic 0.
    pub level_db: f64,
    /// Speed at which the level is `level_db` (m/s).
    pub reference_speed_m_s: f64,
    /// Time constant of the speed smoothing (s).
    pub smoothing_s: f64,
}

/// How a plane reflects (amplitude reflection coefficient).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reflection {
    /// The same at all frequencies (1.0 = rigid).
    Constant(f64),
    /// A first-order shelf: `low` well below `corner_hz`, `high` well above (a porous surface).
    Shelf {
        /// Reflection at low frequencies.
        low: f64,
        /// Reflection at high frequencies.
        high: f64,
        /// Transition frequency (Hz).
        corner_hz: f64,
    },
}

/// Axis a plane is normal to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaneAxis {
    /// Normal along x (a wall facing the vehicle's nose or tail).
    X,
    /// Normal along y (a side wall).
    Y,
    /// Normal along z (floor or ceiling).
    Z,
}

impl PlaneAxis {
    fn index(self) -> usize {
        match self {
            Self::X => 0,
            Self::Y => 1,
            Self::Z => 2,
        }
    }
}

/// A fixed reflecting plane besides the main wall, in the wall frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Normal axis.
    pub axis: PlaneAxis,
    /// Coordinate of the plane along that axis in the wall frame (floor 1 m below: Z, +1.0).
    pub coordinate_m: f64,
    /// Reflection.
    pub reflection: Reflection,
}

impl Plane {
    /// Index of the normal axis (0 = x, 1 = y, 2 = z).
    pub fn axis_index(&self) -> usize {
        self.axis.index()
    }
}

/// Everything the simulator needs to know.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Sample rate (Hz).
    pub sample_rate_hz: f64,
    /// Speed of sound (m/s).
    pub sound_speed_m_s: f64,
    /// Microphones; output channel i = `mics[i]`.
    pub mics: Vec<Mic>,
    /// Sources on the vehicle (propellers).
    pub sources: Vec<Source>,
    /// The main wall (plane x = 0 of the wall frame, at the commanded distance); `None` = free field.
    pub wall: Option<Reflection>,
    /// Further fixed planes (floor, ceiling, second wall).
    pub planes: Vec<Plane>,
    /// Image order: 1 (single reflections) or 2 (also every pair of different planes).
    pub image_order: usize,
    /// Fixed noise sources in the room.
    pub ambient: Vec<AmbientSource>,
    /// Per-mic independent noise.
    pub self_noise: Option<SelfNoise>,
    /// Motion-dependent actuator noise.
    pub actuator: Option<ActuatorNoise>,
    /// If set, all levels are scaled so the propellers' direct sound at mic 0 has this RMS.
    pub output_rms: Option<f64>,
    /// Wall distance used to resolve ambient levels (m).
    pub reference_wall_distance_m: f64,
    /// Wall distances outside this range are clamped (m); the upper end sizes the delay buffers.
    pub wall_distance_range_m: (f64, f64),
}

/// How the propellers of a preset sound.
#[derive(Debug, Clone, PartialEq)]
pub enum PropellerSound {
    /// Independent white noise per propeller.
    White,
    /// Independent pink noise per propeller.
    Pink,
    /// Synthetic propellers with these parameters (each with its own rate offset and phases).
    Synthetic(PropellerParams),
    /// The real recordings: propeller i plays crazyflie motor (i mod 4) + 1, starting
    /// `i * RECORDING_SEGMENT_SPACING_S` into the file.
    Recorded,
}

impl PropellerSound {
    /// The signal of propeller `i`.
    pub fn model_for(&self, i: usize) -> SignalModel {
        match self {
            Self::White => SignalModel::White,
            Self::Pink => SignalModel::Pink,
            Self::Synthetic(p) => SignalModel::Propeller(p.clone()),
            Self::Recorded => SignalModel::Recording {
                path: propeller_noise_file(CRAZYFLIE_MOTOR_FILES[i % CRAZYFLIE_MOTOR_FILES.len()]),
                channel: 0,
                offset_s: i as f64 * RECORDING_SEGMENT_SPACING_S,
            },
        }
    }
}

impl Scene {
    /// A scene for `geometry`: rigid wall, no other planes, no noise, levels normalised to
    /// [`DEFAULT_OUTPUT_RMS`], every propeller with unit level and the given sound.
    pub fn from_geometry(
        geometry: &VehicleGeometry,
        sample_rate_hz: f64,
        sound: &PropellerSound,
    ) -> Self {
        Self {
            sample_rate_hz,
            sound_speed_m_s: geometry.sound_speed_m_s,
            mics: geometry
                .mics
                .iter()
                .map(|&position_m| Mic { position_m, gain_db: 0.0, timing_offset_s: 0.0 })
                .collect(),
            sources: geometry
                .propellers
                .iter()
                .enumerate()
                .map(|(i, &position_m)| Source {
                    position_m,
                    signal: sound.model_for(i),
                    level: 1.0,
                })
                .collect(),
            wall: Some(Reflection::Constant(1.0)),
            planes: Vec::new(),
            image_order: 1,
            ambient: Vec::new(),
            self_noise: None,
            actuator: None,
            output_rms: Some(DEFAULT_OUTPUT_RMS),
            reference_wall_distance_m: 1.0,
            wall_distance_range_m: (geometry.front_extent_m() + 0.002, 20.0),
        }
    }

    /// The paper's vehicle ([`VehicleGeometry::paper_vehicle`]) at 44.1 kHz, rigid wall.
    pub fn paper_vehicle(sound: &PropellerSound) -> Self {
        Self::from_geometry(&VehicleGeometry::paper_vehicle(), DEFAULT_SAMPLE_RATE_HZ, sound)
    }

    /// The paper's 2-D simulation ([`VehicleGeometry::paper_2d`]): white noise, no ambient noise,
    /// with the sources selected by `p0`, `p3`. Wall distance: [`crate::geometry::PAPER_2D_WALL_DISTANCE_M`].
    pub fn paper_2d(p0: bool, p3: bool) -> Self {
        let mut g = VehicleGeometry::paper_2d();
        let keep = [p0, p3];
        let mut i = 0;
        g.propellers.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        Self::from_geometry(&g, DEFAULT_SAMPLE_RATE_HZ, &PropellerSound::White)
    }

    /// Adds per-mic self-noise.
    pub fn with_self_noise(mut self, color: NoiseColor, snr_db: f64) -> Self {
        self.self_noise = Some(SelfNoise { color, snr_db });
        self
    }

    /// Sets the main wall's reflection.
    pub fn with_wall_reflection(mut self, reflection: Reflection) -> Self {
        self.wall = Some(reflection);
        self
    }

    /// Adds a floor `depth_m` below the array.
    pub fn with_floor(mut self, depth_m: f64, reflection: Reflection) -> Self {
        self.planes.push(Plane { axis: PlaneAxis::Z, coordinate_m: depth_m, reflection });
        self
    }

    /// Adds an ambient point source.
    pub fn with_ambient(
        mut self,
        position_m: [f64; 3],
        signal: SignalModel,
        level_db: f64,
    ) -> Self {
        self.ambient.push(AmbientSource { position_m, signal, level_db });
        self
    }

    /// Gives mic 0 a gain error of `gain_db` and a timing error of `timing_offset_s`.
    pub fn with_mic_mismatch(mut self, gain_db: f64, timing_offset_s: f64) -> Self {
        if let Some(m) = self.mics.first_mut() {
            m.gain_db = gain_db;
            m.timing_offset_s = timing_offset_s;
        }
        self
    }

    /// Adds motion-dependent actuator noise.
    pub fn with_actuator(mut self, actuator: ActuatorNoise) -> Self {
        self.actuator = Some(actuator);
        self
    }

    /// The vehicle geometry of this scene (mic and propeller positions).
    pub fn geometry(&self) -> VehicleGeometry {
        VehicleGeometry {
            sound_speed_m_s: self.sound_speed_m_s,
            mics: self.mics.iter().map(|m| m.position_m).collect(),
            propellers: self.sources.iter().map(|s| s.position_m).collect(),
        }
    }
}

impl ActuatorNoise {
    /// An arm/gimbal actuator 0.2 m behind and 0.15 m below the array, pink noise, `level_db` at 0.5 m/s,
    /// speed smoothed over 50 ms.
    pub fn arm_mount(level_db: f64) -> Self {
        Self {
            position_m: [-0.2, 0.0, 0.15],
            signal: SignalModel::Pink,
            level_db,
            reference_speed_m_s: 0.5,
            smoothing_s: 0.05,
        }
    }
}
