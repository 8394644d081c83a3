//! Vehicle geometry for the simulator: microphone and propeller positions in the body frame.
//!
//! Body frame FRD (x forward = array axis towards the wall, y right, z down), metres, origin at the
//! array centre; the same convention as `propsonar_dsp::Geometry` and DESIGN.md's geometry file.

/// Speed of sound used by the presets (the paper's value, dry air at about 20 degC).
pub const PAPER_SOUND_SPEED_M_S: f64 = 343.0;
/// Microphone spacing of the paper's array (15 mm, on the axis normal to the wall).
pub const PAPER_MIC_SPACING_M: f64 = 0.015;
/// Distance from the rear microphone to the front propellers' centres, along x (paper, Sec. III-A).
pub const PAPER_REAR_MIC_TO_FRONT_PROPS_M: f64 = 0.350;
/// Propeller diameter of the paper's vehicle (205 mm).
pub const PAPER_PROP_DIAMETER_M: f64 = 0.205;
/// Our choice (the paper gives none): motors on a 320 mm square, so the front pair is +-160 mm
/// either side of the array (115 mm between tips of 205 mm props), the rear pair 320 mm behind,
/// a 450 mm-class frame (diagonal 453 mm), which is what 8-inch props are flown on.
pub const PAPER_MOTOR_SQUARE_SIDE_M: f64 = 0.320;

/// Microphone and propeller positions (body frame, metres) and the speed of sound.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleGeometry {
    /// Speed of sound in m/s.
    pub sound_speed_m_s: f64,
    /// Microphone positions; channel i of the audio is `mics[i]` (ch0 = front, wall side).
    pub mics: Vec<[f64; 3]>,
    /// Propeller hub positions (acoustic centres of the rotor noise).
    pub propellers: Vec<[f64; 3]>,
}

impl VehicleGeometry {
    /// The paper's quad-rotor (DESIGN.md's default geometry file): mics at x = +-7.5 mm, front
    /// props 350 mm behind the rear mic at y = +-160 mm, rear props 320 mm further back.
    pub fn paper_vehicle() -> Self {
        let half = PAPER_MIC_SPACING_M / 2.0;
        let front_x = -half - PAPER_REAR_MIC_TO_FRONT_PROPS_M;
        let rear_x = front_x - PAPER_MOTOR_SQUARE_SIDE_M;
        let y = PAPER_MOTOR_SQUARE_SIDE_M / 2.0;
        Self {
            sound_speed_m_s: PAPER_SOUND_SPEED_M_S,
            mics: vec![[half, 0.0, 0.0], [-half, 0.0, 0.0]],
            propellers: vec![
                [front_x, -y, 0.0],
                [front_x, y, 0.0],
                [rear_x, -y, 0.0],
                [rear_x, y, 0.0],
            ],
        }
    }

    /// The paper's 2-D simulation (Sec. II-B, Fig. 2 right) in our body frame. The paper has the wall
    /// at y = 0, mics at (0, -0.1475) and (0, -0.1625), P0 at (-0.1375, -0.255), P3 at
    /// (-0.1375, -0.731314): body x = paper y + 0.155, body y = paper x, z = 0; the array centre is
    /// [`PAPER_2D_WALL_DISTANCE_M`] from the wall. Propellers: `[P0, P3]`.
    pub fn paper_2d() -> Self {
        let to_body = |px: f64, py: f64| [py + PAPER_2D_WALL_DISTANCE_M, px, 0.0];
        Self {
            sound_speed_m_s: PAPER_SOUND_SPEED_M_S,
            mics: vec![to_body(0.0, -0.1475), to_body(0.0, -0.1625)],
            propellers: vec![to_body(-0.1375, -0.255), to_body(-0.1375, -0.731314)],
        }
    }

    /// Geometry-aware echo lag (s) for propeller `prop` heard at microphone `mic` with the wall at
    /// `wall_distance_m` from the array centre: image path minus direct path (DESIGN.md formula).
    pub fn echo_lag_s(&self, prop: usize, mic: usize, wall_distance_m: f64) -> f64 {
        let p = self.propellers[prop];
        let m = self.mics[mic];
        let image_x = 2.0 * wall_distance_m - p[0];
        let lateral2 = (p[1] - m[1]).powi(2) + (p[2] - m[2]).powi(2);
        let image = ((image_x - m[0]).powi(2) + lateral2).sqrt();
        let direct = ((p[0] - m[0]).powi(2) + lateral2).sqrt();
        (image - direct) / self.sound_speed_m_s
    }

    /// Mean over propellers and microphones of [`Self::echo_lag_s`]: the lag the estimator should find.
    pub fn mean_echo_lag_s(&self, wall_distance_m: f64) -> f64 {
        let mut sum = 0.0;
        for p in 0..self.propellers.len() {
            for m in 0..self.mics.len() {
                sum += self.echo_lag_s(p, m, wall_distance_m);
            }
        }
        sum / (self.propellers.len() * self.mics.len()).max(1) as f64
    }

    /// Largest x of any microphone or propeller: the wall must be further than this.
    pub fn front_extent_m(&self) -> f64 {
        self.mics.iter().chain(&self.propellers).map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Wall distance from the array centre in the paper's 2-D simulation: (0.1475 + 0.1625) / 2.
pub const PAPER_2D_WALL_DISTANCE_M: f64 = 0.155;
