//! Vehicle geometry (mics, propellers, sound speed) and the wall-echo delay <-> wall-distance relation
//! it implies. FRD body frame, metres, origin at the array centre, the wall is the plane x = distance.
//! Not the acoustic scene: reflections, sources and noise live in propsonar-sim.

use heapless::Vec;

/// Most propellers a geometry can hold (an octocopter).
pub const MAX_PROPELLERS: usize = 8;

/// Speed of sound in air at about 20 degC (DESIGN.md, paper Sec. II).
pub const DEFAULT_SOUND_SPEED_M_S: f32 = 343.0;

/// Half the mic spacing of the paper's array (15 mm, paper Sec. III-A).
const PAPER_MIC_HALF_SPACING_M: f32 = 0.0075;
/// Front propeller hubs of the paper vehicle: 350 mm behind the rear mic (paper Sec. III-A), so
/// 357.5 mm behind the array centre; +-160 mm to the sides (DESIGN.md's geometry file).
const PAPER_FRONT_PROP_X_M: f32 = -0.3575;
const PAPER_PROP_Y_M: f32 = 0.16;
/// Rear propellers: the paper only gives the front pair. We assume a square frame, i.e. the rear pair
/// sits one front-pair spacing (2 x 160 mm) further back.
const PAPER_REAR_PROP_X_M: f32 = PAPER_FRONT_PROP_X_M - 2.0 * PAPER_PROP_Y_M;

/// Bisection steps of `distance_from_delay_m`: 2^-40 of the bracket is far below f32 resolution.
const INVERSE_BISECTION_STEPS: usize = 40;

/// Mics and propellers of one vehicle. Channel order of the audio = order of `mics`:
/// `mics[0]` is the front (wall side) mic, `mics[1]` the rear one.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Geometry {
    pub sound_speed_m_s: f32,
    /// Exactly two `[x, y, z]`; a file with another count is refused, not truncated.
    #[cfg_attr(feature = "serde", serde(deserialize_with = "exact::pair"))]
    pub mics: [[f32; 3]; 2],
    /// Propeller hub positions. In the TOML file these are `[[propeller]]` tables with a `position`.
    #[cfg_attr(feature = "serde", serde(rename = "propeller", with = "propeller_tables"))]
    pub propellers: Vec<[f32; 3], MAX_PROPELLERS>,
}

/// Why a geometry cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeometryError {
    /// Sound speed not finite or not positive.
    SoundSpeed,
    /// A coordinate is NaN or infinite.
    NonFinite,
    /// The two mics are at the same place.
    CoincidentMics,
    /// No propeller: nothing illuminates the wall.
    NoPropellers,
}

impl core::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::SoundSpeed => "sound speed must be finite and positive",
            Self::NonFinite => "a mic or propeller coordinate is not finite",
            Self::CoincidentMics => "the two mics are at the same position",
            Self::NoPropellers => "the geometry has no propellers",
        })
    }
}

impl core::error::Error for GeometryError {}

impl Default for Geometry {
    fn default() -> Self {
        Self::paper_vehicle()
    }
}

impl Geometry {
    /// The paper's quad-rotor (DESIGN.md's geometry file): mics 15 mm apart on the x axis, front
    /// propellers 357.5 mm behind the array centre at +-160 mm, rear pair of a square frame behind.
    pub fn paper_vehicle() -> Self {
        let mut propellers = Vec::new();
        for position in [
            [PAPER_FRONT_PROP_X_M, -PAPER_PROP_Y_M, 0.0],
            [PAPER_FRONT_PROP_X_M, PAPER_PROP_Y_M, 0.0],
            [PAPER_REAR_PROP_X_M, -PAPER_PROP_Y_M, 0.0],
            [PAPER_REAR_PROP_X_M, PAPER_PROP_Y_M, 0.0],
        ] {
            // 4 <= MAX_PROPELLERS: cannot fail.
            let _ = propellers.push(position);
        }
        Self {
            sound_speed_m_s: DEFAULT_SOUND_SPEED_M_S,
            mics: [[PAPER_MIC_HALF_SPACING_M, 0.0, 0.0], [-PAPER_MIC_HALF_SPACING_M, 0.0, 0.0]],
            propellers,
        }
    }

    /// Checks that the geometry describes something an estimator can use.
    pub fn validate(&self) -> Result<(), GeometryError> {
        if !(self.sound_speed_m_s.is_finite() && self.sound_speed_m_s > 0.0) {
            return Err(GeometryError::SoundSpeed);
        }
        let all = self.mics.iter().chain(self.propellers.iter());
        if all.flat_map(|p| p.iter()).any(|c| !c.is_finite()) {
            return Err(GeometryError::NonFinite);
        }
        if distance(self.mics[0], self.mics[1]) <= 0.0 {
            return Err(GeometryError::CoincidentMics);
        }
        if self.propellers.is_empty() {
            return Err(GeometryError::NoPropellers);
        }
        Ok(())
    }

    /// Array centre (midpoint of the two mics); the beams are referenced to it.
    pub fn array_centre(&self) -> [f32; 3] {
        let [a, b] = self.mics;
        [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5, (a[2] + b[2]) * 0.5]
    }

    /// Mic spacing in metres.
    pub fn mic_spacing_m(&self) -> f32 {
        distance(self.mics[0], self.mics[1])
    }

    /// Unit vector from the array centre towards the mean propeller position (a look direction for
    /// the reference beam that matches this vehicle better than the bare -x axis).
    pub fn propeller_direction(&self) -> [f32; 3] {
        let centre = self.array_centre();
        let mut sum = [0.0f32; 3];
        for p in &self.propellers {
            let d = sub(*p, centre);
            let n = norm(d).max(f32::MIN_POSITIVE);
            for i in 0..3 {
                sum[i] += d[i] / n;
            }
        }
        let n = norm(sum);
        if n > 0.0 {
            [sum[0] / n, sum[1] / n, sum[2] / n]
        } else {
            [-1.0, 0.0, 0.0]
        }
    }

    /// Wall-echo lag at `point` for a wall at `wall_distance_m` (plane x = distance): for each
    /// propeller, (|point - image| - |point - propeller|) / c, i.e. DESIGN.md's
    /// (sqrt((2D + a)^2 + w^2) - sqrt(a^2 + w^2)) / c for a point on the axis. The propellers are
    /// combined with weights 1 / (direct path x echo path), the amplitude each one's echo term has in
    /// a cross-spectrum, so this is the lag where the merged correlation peak sits.
    pub fn echo_delay_at_s(&self, point: [f32; 3], wall_distance_m: f32) -> f32 {
        let mut weighted = 0.0f32;
        let mut weights = 0.0f32;
        for p in &self.propellers {
            let image = [2.0 * wall_distance_m - p[0], p[1], p[2]];
            let direct_m = distance(point, *p).max(f32::MIN_POSITIVE);
            let echo_m = distance(point, image).max(f32::MIN_POSITIVE);
            let weight = 1.0 / (direct_m * echo_m);
            weighted += weight * (echo_m - direct_m);
            weights += weight;
        }
        if weights > 0.0 {
            weighted / weights / self.sound_speed_m_s
        } else {
            2.0 * wall_distance_m / self.sound_speed_m_s
        }
    }

    /// Geometry-aware echo lag at the array centre (where both beams are referenced): shorter than
    /// 2d/c because the propellers are behind and beside the array.
    pub fn echo_delay_s(&self, wall_distance_m: f32) -> f32 {
        self.echo_delay_at_s(self.array_centre(), wall_distance_m)
    }

    /// Inverse of [`Geometry::echo_delay_s`]: the wall distance (from the array centre) whose echo
    /// lag is `delay_s`. Monotonic, so solved by bisection; 0 for lags at or below the lag of a wall
    /// touching the array.
    pub fn distance_from_delay_m(&self, delay_s: f32) -> f32 {
        if !delay_s.is_finite() || delay_s <= self.echo_delay_s(0.0) {
            return 0.0;
        }
        // The lag grows at most like 2d/c, so d >= delay c / 2; widen until the bracket holds it.
        let mut low = 0.0f32;
        let mut high = (delay_s * self.sound_speed_m_s).max(1e-3);
        let mut widen = 0;
        while self.echo_delay_s(high) < delay_s && widen < 64 {
            low = high;
            high *= 2.0;
            widen += 1;
        }
        for _ in 0..INVERSE_BISECTION_STEPS {
            let mid = 0.5 * (low + high);
            let (l, h) = if self.echo_delay_s(mid) < delay_s { (mid, high) } else { (low, mid) };
            // A step that changes nothing is a fixed point: every later step would repeat it.
            if l == low && h == high {
                break;
            }
            (low, high) = (l, h);
        }
        0.5 * (low + high)
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f32; 3]) -> f32 {
    libm::sqrtf(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    norm(sub(a, b))
}

/// `[[propeller]] position = [x, y, z]` tables <-> the bare position list.
#[cfg(feature = "serde")]
mod propeller_tables {
    use super::MAX_PROPELLERS;
    use heapless::Vec;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Propeller {
        #[serde(deserialize_with = "super::exact::point")]
        position: [f32; 3],
    }

    pub fn serialize<S: Serializer>(
        positions: &Vec<[f32; 3], MAX_PROPELLERS>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let tables: Vec<Propeller, MAX_PROPELLERS> =
            positions.iter().map(|&position| Propeller { position }).collect();
        tables.serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Vec<[f32; 3], MAX_PROPELLERS>, D::Error> {
        let tables = Vec::<Propeller, MAX_PROPELLERS>::deserialize(deserializer)?;
        Ok(tables.iter().map(|p| p.position).collect())
    }
}

/// Fixed-length arrays that refuse sequences of another length: serde's `[T; N]` reads the first
/// N elements and, with the toml decoder, silently drops any extra ones (a third mic, a 4th coordinate).
#[cfg(feature = "serde")]
mod exact {
    use heapless::Vec;
    use serde::de::Error;
    use serde::{Deserialize, Deserializer};

    /// One `[x, y, z]`.
    pub fn point<'de, D: Deserializer<'de>>(deserializer: D) -> Result<[f32; 3], D::Error> {
        let v = Vec::<f32, 3>::deserialize(deserializer)?;
        v.into_array().map_err(|v| D::Error::invalid_length(v.len(), &"3 coordinates [x, y, z]"))
    }

    #[derive(Deserialize)]
    #[serde(transparent)]
    struct Point(#[serde(deserialize_with = "point")] [f32; 3]);

    /// Exactly two points.
    pub fn pair<'de, D: Deserializer<'de>>(deserializer: D) -> Result<[[f32; 3]; 2], D::Error> {
        let v = Vec::<Point, 2>::deserialize(deserializer)?;
        match v.as_slice() {
            [a, b] => Ok([a.0, b.0]),
            other => Err(D::Error::invalid_length(other.len(), &"exactly 2 microphones")),
        }
    }
}
