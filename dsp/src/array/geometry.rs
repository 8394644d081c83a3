//! The array's geometry: 2..=8 mics anywhere (channel order = `mics`), the propellers, and the
//! echo model of a plane wall of any orientation (the image of each propeller across the plane:
//! its arrival direction and lag at the array centre). Not the two-mic [`Geometry`], which stays
//! as it is for the two-mic estimator; a pair converts both ways.

use heapless::Vec;

use crate::geometry::{Geometry, GeometryError, MAX_PROPELLERS};

/// Most microphones an array holds.
pub const MAX_MICS: usize = 8;
/// Fewest microphones an array holds (the paper's pair).
pub const MIN_MICS: usize = 2;
/// Mics closer than this to the line through two others count as collinear (m): the array then
/// only measures the angle to its axis, not an azimuth and an elevation.
const COLLINEAR_TOLERANCE_M: f32 = 1e-3;
/// Bisection steps of the lag -> distance inverse: 2^-40 of the bracket, far below f32.
const INVERSE_BISECTION_STEPS: usize = 40;
/// Most regula falsi steps inside the propellers' own distances, and the lag error it stops at
/// (1 ns: 0.2 um of distance).
const BRACKET_STEPS: usize = 16;
const LAG_TOLERANCE_S: f32 = 1e-9;

/// Mics and propellers of one vehicle with an array. FRD body frame, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayGeometry {
    pub sound_speed_m_s: f32,
    /// 2..=MAX_MICS positions; audio channel i is `mics[i]`.
    pub mics: Vec<[f32; 3], MAX_MICS>,
    /// Propeller hub positions.
    pub propellers: Vec<[f32; 3], MAX_PROPELLERS>,
}

/// Why an array geometry cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArrayGeometryError {
    /// What the two-mic geometry also refuses (sound speed, non-finite, no propellers).
    Geometry(GeometryError),
    /// Fewer than MIN_MICS or more than MAX_MICS mics.
    MicCount { got: usize },
    /// Two mics at the same place.
    CoincidentMics { first: usize, second: usize },
}

impl core::fmt::Display for ArrayGeometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Geometry(e) => write!(f, "{e}"),
            Self::MicCount { got } => {
                write!(f, "an array needs {MIN_MICS}..={MAX_MICS} microphones, got {got}")
            }
            Self::CoincidentMics { first, second } => {
                write!(f, "mics {first} and {second} are at the same position")
            }
        }
    }
}

impl core::error::Error for ArrayGeometryError {}

/// The echo of the propellers off one plane as the array centre hears it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EchoModel {
    /// Unit vector from the array centre towards the (weighted) propeller images.
    pub direction: [f32; 3],
    /// Echo lag after the direct sound at the centre (s), weighted like [`Geometry::echo_delay_s`].
    pub delay_s: f32,
}

impl From<&Geometry> for ArrayGeometry {
    fn from(g: &Geometry) -> Self {
        let mut mics = Vec::new();
        for m in g.mics {
            // 2 <= MAX_MICS: cannot fail.
            let _ = mics.push(m);
        }
        Self { sound_speed_m_s: g.sound_speed_m_s, mics, propellers: g.propellers.clone() }
    }
}

impl ArrayGeometry {
    /// Checks the geometry (what [`Geometry::validate`] checks, for any mic count).
    pub fn validate(&self) -> Result<(), ArrayGeometryError> {
        if !(MIN_MICS..=MAX_MICS).contains(&self.mics.len()) {
            return Err(ArrayGeometryError::MicCount { got: self.mics.len() });
        }
        if !(self.sound_speed_m_s.is_finite() && self.sound_speed_m_s > 0.0) {
            return Err(ArrayGeometryError::Geometry(GeometryError::SoundSpeed));
        }
        let all = self.mics.iter().chain(self.propellers.iter());
        if all.flat_map(|p| p.iter()).any(|c| !c.is_finite()) {
            return Err(ArrayGeometryError::Geometry(GeometryError::NonFinite));
        }
        for (i, a) in self.mics.iter().enumerate() {
            for (j, b) in self.mics.iter().enumerate().skip(i + 1) {
                if norm(sub(*a, *b)) <= 0.0 {
                    return Err(ArrayGeometryError::CoincidentMics { first: i, second: j });
                }
            }
        }
        if self.propellers.is_empty() {
            return Err(ArrayGeometryError::Geometry(GeometryError::NoPropellers));
        }
        Ok(())
    }

    /// The two-mic geometry, when there are exactly two mics.
    pub fn to_pair(&self) -> Option<Geometry> {
        match self.mics.as_slice() {
            [a, b] => Some(Geometry {
                sound_speed_m_s: self.sound_speed_m_s,
                mics: [*a, *b],
                propellers: self.propellers.clone(),
            }),
            _ => None,
        }
    }

    /// Centroid of the mics: the steering reference.
    pub fn centre(&self) -> [f32; 3] {
        let mut c = [0.0f32; 3];
        for m in &self.mics {
            for i in 0..3 {
                c[i] += m[i];
            }
        }
        let n = self.mics.len().max(1) as f32;
        c.map(|v| v / n)
    }

    /// Mic `m` relative to the centre.
    pub fn relative_mic(&self, m: usize) -> [f32; 3] {
        sub(self.mics[m], self.centre())
    }

    /// True when some mic lies off the line through the two farthest-apart mics: the array then
    /// resolves azimuth and elevation (a plane or volume), not only the angle to its axis.
    pub fn resolves_direction(&self) -> bool {
        let (a, b) = self.farthest_pair();
        let axis = sub(self.mics[b], self.mics[a]);
        let len = norm(axis);
        if len <= 0.0 {
            return false;
        }
        self.mics.iter().any(|m| {
            let r = sub(*m, self.mics[a]);
            norm(cross(r, axis)) / len > COLLINEAR_TOLERANCE_M
        })
    }

    /// False for a planar array whose plane is horizontal (all mics at one z, within
    /// COLLINEAR_TOLERANCE_M): it hears elevation +e and -e alike and the size of a small
    /// elevation hardly at all, so the estimator holds the elevation at 0 and reports the fan's
    /// variance. True for arrays with height.
    pub fn resolves_elevation(&self) -> bool {
        let z0 = self.mics.first().map_or(0.0, |m| m[2]);
        self.mics.iter().any(|m| libm::fabsf(m[2] - z0) > COLLINEAR_TOLERANCE_M)
    }

    /// Unit vector along the array's longest baseline, signed towards +x (the wall side): the only
    /// look direction a collinear array has.
    pub fn axis(&self) -> [f32; 3] {
        let (a, b) = self.farthest_pair();
        let mut axis = normalise(sub(self.mics[a], self.mics[b]));
        if axis[0] < 0.0 {
            axis = axis.map(|v| -v);
        }
        axis
    }

    fn farthest_pair(&self) -> (usize, usize) {
        let mut best = (0, 1.min(self.mics.len().saturating_sub(1)), -1.0f32);
        for (i, a) in self.mics.iter().enumerate() {
            for (j, b) in self.mics.iter().enumerate().skip(i + 1) {
                let d = norm(sub(*a, *b));
                if d > best.2 {
                    best = (i, j, d);
                }
            }
        }
        (best.0, best.1)
    }

    /// The propellers' echo off the plane {x : normal . (x - centre) = distance_m} (`normal` a unit
    /// vector): each propeller's image, combined with weights 1 / (direct path x echo path) as in
    /// [`Geometry::echo_delay_at_s`].
    pub fn echo(&self, normal: [f32; 3], distance_m: f32) -> EchoModel {
        let centre = self.centre();
        let (mut weighted_lag, mut weights) = (0.0f32, 0.0f32);
        let mut direction = [0.0f32; 3];
        for p in &self.propellers {
            let s = sub(*p, centre);
            let image = add(s, scale(normal, 2.0 * (distance_m - dot(normal, s))));
            let direct_m = norm(s).max(f32::MIN_POSITIVE);
            let echo_m = norm(image).max(f32::MIN_POSITIVE);
            let weight = 1.0 / (direct_m * echo_m);
            weighted_lag += weight * (echo_m - direct_m);
            weights += weight;
            direction = add(direction, scale(image, weight / echo_m));
        }
        if weights <= 0.0 {
            return EchoModel {
                direction: normal,
                delay_s: 2.0 * distance_m / self.sound_speed_m_s,
            };
        }
        EchoModel {
            direction: normalise(direction),
            delay_s: weighted_lag / weights / self.sound_speed_m_s,
        }
    }

    /// Propeller `index`'s echo off the same plane as [`Self::echo`]: the direction of its image
    /// from the centre, its lag, and its weight 1 / (direct path x echo path).
    pub fn echo_of(&self, index: usize, normal: [f32; 3], distance_m: f32) -> (EchoModel, f32) {
        let s = sub(self.propellers[index], self.centre());
        let image = add(s, scale(normal, 2.0 * (distance_m - dot(normal, s))));
        let direct_m = norm(s).max(f32::MIN_POSITIVE);
        let echo_m = norm(image).max(f32::MIN_POSITIVE);
        let model = EchoModel {
            direction: scale(image, 1.0 / echo_m),
            delay_s: (echo_m - direct_m) / self.sound_speed_m_s,
        };
        (model, 1.0 / (direct_m * echo_m))
    }

    /// The distance along `normal` at which propeller `index`'s own echo lag is `delay_s`: with
    /// s the propeller from the centre, the image's path |s|^2 + 4 d (d - n.s) = L^2 (L the
    /// echo path |s| + c delay) gives d = (n.s + sqrt((n.s)^2 + L^2 - |s|^2)) / 2.
    pub fn distance_for_propeller_m(&self, index: usize, normal: [f32; 3], delay_s: f32) -> f32 {
        if !delay_s.is_finite() || delay_s <= 0.0 {
            return 0.0;
        }
        let s = sub(self.propellers[index], self.centre());
        let ns = dot(normal, s);
        let direct = norm(s);
        let path = direct + delay_s * self.sound_speed_m_s;
        let disc = ns * ns + (path - direct) * (path + direct);
        (0.5 * (ns + libm::sqrtf(disc.max(0.0)))).max(0.0)
    }

    /// The distance along `normal` whose echo lag is `delay_s` (0 at or below a touching wall's).
    /// The weighted lag lies between the propellers' own lags, so the root lies between their
    /// own distances ([`Self::distance_for_propeller_m`]): regula falsi in that bracket.
    pub fn distance_from_delay_m(&self, normal: [f32; 3], delay_s: f32) -> f32 {
        let lag = |d: f32| self.echo(normal, d).delay_s;
        // At d = 0 every image is as far as its propeller: lag 0.
        if !delay_s.is_finite() || delay_s <= 0.0 {
            return 0.0;
        }
        let (mut low, mut high) = (f32::INFINITY, 0.0f32);
        for p in 0..self.propellers.len() {
            let d = self.distance_for_propeller_m(p, normal, delay_s);
            (low, high) = (low.min(d), high.max(d));
        }
        if !(low <= high && lag(low) <= delay_s && lag(high) >= delay_s) {
            return self.invert_lag(lag, delay_s);
        }
        // Regula falsi (Illinois): the lag is nearly linear in d across the bracket.
        let (mut fa, mut fb) = (lag(low) - delay_s, lag(high) - delay_s);
        if fb - fa <= 0.0 {
            return 0.5 * (low + high);
        }
        let mut side = 0i8;
        let mut x = 0.5 * (low + high);
        for _ in 0..BRACKET_STEPS {
            x = (low * fb - high * fa) / (fb - fa);
            let fx = lag(x) - delay_s;
            if libm::fabsf(fx) <= LAG_TOLERANCE_S || high - low <= f32::EPSILON * high {
                break;
            }
            if fx > 0.0 {
                (high, fb) = (x, fx);
                if side == -1 {
                    fa *= 0.5;
                }
                side = -1;
            } else {
                (low, fa) = (x, fx);
                if side == 1 {
                    fb *= 0.5;
                }
                side = 1;
            }
        }
        x
    }

    /// The d >= 0 where the increasing `lag(d)` reaches `delay_s`, by bisection.
    fn invert_lag(&self, lag: impl Fn(f32) -> f32, delay_s: f32) -> f32 {
        if !delay_s.is_finite() || delay_s <= lag(0.0) {
            return 0.0;
        }
        let mut low = 0.0f32;
        let mut high = (delay_s * self.sound_speed_m_s).max(1e-3);
        let mut widen = 0;
        while lag(high) < delay_s && widen < 64 {
            low = high;
            high *= 2.0;
            widen += 1;
        }
        for _ in 0..INVERSE_BISECTION_STEPS {
            let mid = 0.5 * (low + high);
            if lag(mid) < delay_s {
                low = mid;
            } else {
                high = mid;
            }
        }
        0.5 * (low + high)
    }
}

/// FRD unit vector of azimuth `azimuth_rad` (positive to the right, +y) and elevation
/// `elevation_rad` (positive up, -z) from the +x axis.
pub fn direction_from_angles(azimuth_rad: f32, elevation_rad: f32) -> [f32; 3] {
    let (sa, ca) = (libm::sinf(azimuth_rad), libm::cosf(azimuth_rad));
    let (se, ce) = (libm::sinf(elevation_rad), libm::cosf(elevation_rad));
    [ce * ca, ce * sa, -se]
}

/// Inverse of [`direction_from_angles`]: (azimuth, elevation) of a unit vector.
pub fn angles_from_direction(u: [f32; 3]) -> (f32, f32) {
    let u = normalise(u);
    (libm::atan2f(u[1], u[0]), libm::asinf((-u[2]).clamp(-1.0, 1.0)))
}

pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn scale(a: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn norm(a: [f32; 3]) -> f32 {
    libm::sqrtf(dot(a, a))
}

pub(crate) fn normalise(a: [f32; 3]) -> [f32; 3] {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [1.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side_m: f32) -> ArrayGeometry {
        let h = side_m / 2.0;
        let mut g = ArrayGeometry::from(&Geometry::paper_vehicle());
        g.mics.clear();
        for m in [[h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0], [-h, h, 0.0]] {
            g.mics.push(m).expect("4 <= 8");
        }
        g
    }

    #[test]
    fn along_x_the_echo_model_is_the_two_mic_one() {
        let pair = Geometry::paper_vehicle();
        let array = ArrayGeometry::from(&pair);
        for d in [0.1f32, 0.3, 1.0, 2.5] {
            let e = array.echo([1.0, 0.0, 0.0], d);
            assert!((e.delay_s - pair.echo_delay_s(d)).abs() < 1e-9, "d = {d}");
            assert!((e.direction[0] - 1.0).abs() < 1e-6 && e.direction[1].abs() < 1e-6);
            let back = array.distance_from_delay_m([1.0, 0.0, 0.0], e.delay_s);
            assert!((back - d).abs() < 1e-4, "{back} vs {d}");
        }
        assert_eq!(array.to_pair(), Some(pair));
    }

    #[test]
    fn a_single_propeller_image_is_the_mirror_point() {
        let mut g = square(0.04);
        g.propellers.clear();
        g.propellers.push([-0.2, 0.1, 0.05]).expect("1 <= 8");
        let n = normalise([1.0, 0.3, -0.2]);
        let d = 0.7;
        // Brute force: mirror across the plane n . x = d.
        let s = [-0.2f32, 0.1, 0.05];
        let k = 2.0 * (d - dot(n, s));
        let image = [s[0] + k * n[0], s[1] + k * n[1], s[2] + k * n[2]];
        let e = g.echo(n, d);
        let want = normalise(image);
        assert!(norm(sub(e.direction, want)) < 1e-6);
        assert!((e.delay_s - (norm(image) - norm(s)) / g.sound_speed_m_s).abs() < 1e-8);
    }

    #[test]
    fn geometry_checks_and_collinearity() {
        assert!(square(0.035).resolves_direction());
        let pair = ArrayGeometry::from(&Geometry::paper_vehicle());
        assert!(!pair.resolves_direction());
        assert_eq!(pair.axis(), [1.0, 0.0, 0.0]);
        let mut line = square(0.035);
        line.mics.clear();
        for x in [0.02f32, 0.0, -0.02] {
            line.mics.push([x, 0.0, 0.0]).expect("3 <= 8");
        }
        assert!(!line.resolves_direction());
        let mut one = line.clone();
        one.mics.truncate(1);
        assert_eq!(one.validate(), Err(ArrayGeometryError::MicCount { got: 1 }));
        let mut twin = square(0.035);
        twin.mics[2] = twin.mics[0];
        assert_eq!(
            twin.validate(),
            Err(ArrayGeometryError::CoincidentMics { first: 0, second: 2 })
        );
        for (az, el) in [(0.3f32, -0.2f32), (-1.0, 0.5), (0.0, 0.0)] {
            let (a, e) = angles_from_direction(direction_from_angles(az, el));
            assert!((a - az).abs() < 1e-6 && (e - el).abs() < 1e-6);
        }
    }
}
