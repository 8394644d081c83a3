//! The simulator's true vehicle state from a real autopilot SITL (ArduPilot's SIM_STATE, PX4 SIH's
//! HIL_STATE_QUATERNION), as a local north/east position at millimetre resolution, so that a
//! simulated sensor sees the true wall and not the autopilot's wandering position estimate.
//!
//! Both messages carry latitude/longitude in degE7 (1.1 cm steps) and the true velocity. The
//! position is the velocity integrated between fixes and pulled towards each fix with a time
//! constant of [`FIX_TIME_CONSTANT_S`], which averages the 1.1 cm steps down to millimetres while
//! never drifting from the fixes. The local frame (the one `--wall-north` is given in) is the
//! autopilot's LOCAL_POSITION_NED frame: exactly, from the latitude/longitude of its origin
//! (GPS_GLOBAL_ORIGIN), where the autopilot sends it; until then aligned with its estimate at the
//! first moment both are known (off by the estimate's error at that moment).

use propsonar_dialect::propsonar::{
    GPS_GLOBAL_ORIGIN_DATA, HIL_STATE_QUATERNION_DATA, LOCAL_POSITION_NED_DATA, SIM_STATE_DATA,
};
use propsonar_time::Instant;

/// WGS-84 equatorial radius (m): metres per radian of latitude near the surface, to well under the
/// 0.1 % that matters over the few metres a wall-hold flight moves.
const EARTH_RADIUS_M: f64 = 6_378_137.0;
/// How fast the integrated velocity is pulled to the quantised fixes (s). Long against the 1.1 cm
/// fix steps' dither, short against any velocity bias (a 1 mm/s bias gives 1 mm of error).
pub const FIX_TIME_CONSTANT_S: f64 = 1.0;
/// A gap longer than this between true-state messages restarts the filter at the next fix (s).
const MAX_GAP_S: f64 = 0.5;

/// Where the position comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthSource {
    /// The simulator's true state (SIM_STATE or HIL_STATE_QUATERNION).
    Simulator,
    /// Only LOCAL_POSITION_NED has been seen: the autopilot's estimate, not the truth.
    Estimate,
}

/// One true-state sample in a common form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueFix {
    pub lat_deg_e7: i32,
    pub lon_deg_e7: i32,
    /// True velocity north, east (m/s).
    pub velocity_ne_m_s: [f64; 2],
    /// True heading (rad, 0 = north).
    pub yaw_rad: f64,
}

impl TrueFix {
    /// From ArduPilot's SIM_STATE (its float lat/lon fields hold degE7 too; the `_int` extensions
    /// are the exact ones).
    pub fn from_sim_state(m: &SIM_STATE_DATA) -> Option<Self> {
        if m.lat_int == 0 && m.lon_int == 0 {
            return None;
        }
        Some(TrueFix {
            lat_deg_e7: m.lat_int,
            lon_deg_e7: m.lon_int,
            velocity_ne_m_s: [f64::from(m.vn), f64::from(m.ve)],
            yaw_rad: f64::from(m.yaw),
        })
    }

    /// From PX4 SIH's HIL_STATE_QUATERNION (velocity in cm/s).
    pub fn from_hil_state(m: &HIL_STATE_QUATERNION_DATA) -> Option<Self> {
        if m.lat == 0 && m.lon == 0 {
            return None;
        }
        let [w, x, y, z] = m.attitude_quaternion.map(f64::from);
        let yaw_rad = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        Some(TrueFix {
            lat_deg_e7: m.lat,
            lon_deg_e7: m.lon,
            velocity_ne_m_s: [f64::from(m.vx) / 100.0, f64::from(m.vy) / 100.0],
            yaw_rad,
        })
    }
}

/// The tracker: feed it messages with their receive time, read the position.
#[derive(Debug, Clone, Default)]
pub struct TrueState {
    /// The first fix: the origin of the tracker's own north/east frame.
    reference: Option<(i32, i32)>,
    /// Filtered position in the reference frame and its time.
    filtered: Option<(f64, [f64; 2])>,
    velocity_ne_m_s: [f64; 2],
    yaw_rad: f64,
    /// Local frame = reference frame + this offset, fixed at alignment.
    local_offset_ne_m: Option<[f64; 2]>,
    /// The local frame's origin (degE7), from GPS_GLOBAL_ORIGIN: the exact alignment.
    origin: Option<(i32, i32)>,
    /// The latest LOCAL_POSITION_NED (time, north, east), used to align and as the fallback.
    last_local: Option<(f64, [f64; 2])>,
}

impl TrueState {
    pub fn new() -> Self {
        Self::default()
    }

    /// A true-state fix received at `now`.
    pub fn handle_fix(&mut self, now: Instant, fix: &TrueFix) {
        let now_s = now.as_secs_f64();
        let reference = *self.reference.get_or_insert((fix.lat_deg_e7, fix.lon_deg_e7));
        let measured = fix_to_ne_m(reference, fix.lat_deg_e7, fix.lon_deg_e7);
        let next = match self.filtered {
            Some((t, ne)) if now_s >= t && now_s - t <= MAX_GAP_S => {
                let dt = now_s - t;
                let gain = 1.0 - (-dt / FIX_TIME_CONSTANT_S).exp();
                let mut out = [0.0; 2];
                for i in 0..2 {
                    // velocity averaged over the step (trapezoid), then the pull to the fix
                    let predicted =
                        ne[i] + 0.5 * (self.velocity_ne_m_s[i] + fix.velocity_ne_m_s[i]) * dt;
                    out[i] = predicted + gain * (measured[i] - predicted);
                }
                out
            }
            _ => measured,
        };
        self.filtered = Some((now_s, next));
        self.velocity_ne_m_s = fix.velocity_ne_m_s;
        self.yaw_rad = fix.yaw_rad;
        self.try_align();
    }

    /// The autopilot's LOCAL_POSITION_NED received at `now`.
    pub fn handle_local_position(&mut self, now: Instant, m: &LOCAL_POSITION_NED_DATA) {
        self.last_local = Some((now.as_secs_f64(), [f64::from(m.x), f64::from(m.y)]));
        if self.filtered.is_none() {
            self.velocity_ne_m_s = [f64::from(m.vx), f64::from(m.vy)];
        }
        self.try_align();
    }

    /// The autopilot's GPS_GLOBAL_ORIGIN: its local frame's origin. From then on the true position
    /// is placed in that frame exactly, whatever its estimate says.
    pub fn handle_origin(&mut self, m: &GPS_GLOBAL_ORIGIN_DATA) {
        if m.latitude == 0 && m.longitude == 0 {
            return;
        }
        let origin = (m.latitude, m.longitude);
        self.origin = Some(origin);
        let reference = *self.reference.get_or_insert(origin);
        self.local_offset_ne_m = Some(fix_to_ne_m(origin, reference.0, reference.1));
    }

    /// True once the local frame is known exactly (GPS_GLOBAL_ORIGIN arrived).
    pub fn has_origin(&self) -> bool {
        self.origin.is_some()
    }

    fn try_align(&mut self) {
        if self.local_offset_ne_m.is_some() {
            return;
        }
        if let (Some((_, truth)), Some((_, local))) = (self.filtered, self.last_local) {
            self.local_offset_ne_m = Some([local[0] - truth[0], local[1] - truth[1]]);
        }
    }

    /// The best position in the autopilot's local frame at `now` (north, east in metres), and
    /// where it comes from; None before anything usable arrived.
    pub fn position_ne_m(&self, now: Instant) -> Option<([f64; 2], TruthSource)> {
        let now_s = now.as_secs_f64();
        match (self.filtered, self.local_offset_ne_m) {
            (Some((t, ne)), Some(offset)) => {
                let dt = (now_s - t).clamp(0.0, MAX_GAP_S);
                let p = [0, 1].map(|i| ne[i] + self.velocity_ne_m_s[i] * dt + offset[i]);
                Some((p, TruthSource::Simulator))
            }
            _ => self.last_local.map(|(_, ne)| (ne, TruthSource::Estimate)),
        }
    }

    /// True (or, before the truth arrives, estimated) speed over ground (m/s).
    pub fn speed_m_s(&self) -> f64 {
        self.velocity_ne_m_s[0].hypot(self.velocity_ne_m_s[1])
    }

    /// True heading (rad), when a true fix has been seen.
    pub fn yaw_rad(&self) -> Option<f64> {
        self.filtered.map(|_| self.yaw_rad)
    }
}

/// North/east metres of (lat, lon) from `reference` (degE7), on the local tangent plane.
fn fix_to_ne_m(reference: (i32, i32), lat_deg_e7: i32, lon_deg_e7: i32) -> [f64; 2] {
    let to_rad = |deg_e7: i64| (deg_e7 as f64 * 1e-7).to_radians();
    let d_lat = to_rad(i64::from(lat_deg_e7) - i64::from(reference.0));
    // wrap the longitude difference across the antimeridian
    let mut d_lon_e7 = i64::from(lon_deg_e7) - i64::from(reference.1);
    if d_lon_e7 > 1_800_000_000 {
        d_lon_e7 -= 3_600_000_000;
    } else if d_lon_e7 < -1_800_000_000 {
        d_lon_e7 += 3_600_000_000;
    }
    let cos_lat = to_rad(i64::from(reference.0)).cos();
    [d_lat * EARTH_RADIUS_M, to_rad(d_lon_e7) * EARTH_RADIUS_M * cos_lat]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// degE7 of latitude per metre north.
    const LAT_E7_PER_M: f64 = 1e7 / (EARTH_RADIUS_M * std::f64::consts::PI / 180.0);
    const HOME: (i32, i32) = (-353_632_610, 1_491_652_299);

    fn fix_at(north_m: f64, vn: f64) -> TrueFix {
        TrueFix {
            lat_deg_e7: HOME.0 + (north_m * LAT_E7_PER_M).round() as i32,
            lon_deg_e7: HOME.1,
            velocity_ne_m_s: [vn, 0.0],
            yaw_rad: 0.0,
        }
    }

    fn local(north_m: f32) -> LOCAL_POSITION_NED_DATA {
        LOCAL_POSITION_NED_DATA { x: north_m, ..Default::default() }
    }

    /// A vehicle moving slowly north: the quantised fixes are 11 mm apart, the tracked position
    /// stays within 2 mm of the truth once settled, and the alignment maps the first true position
    /// onto the first LOCAL_POSITION_NED.
    #[test]
    fn quantised_fixes_and_true_velocity_give_millimetres() {
        let mut s = TrueState::new();
        s.handle_local_position(Instant::from_secs_f64(0.0), &local(5.0));
        let v = 0.013; // m/s: crosses a 1.1 cm quantisation step every ~0.85 s
        let mut worst_m: f64 = 0.0;
        for i in 0..=1000 {
            let t = i as f64 * 0.02; // 50 Hz, 20 s
            let truth = v * t;
            s.handle_fix(Instant::from_secs_f64(t), &fix_at(truth, v));
            if t > 5.0 {
                let (p, src) = s.position_ne_m(Instant::from_secs_f64(t)).expect("position");
                assert_eq!(src, TruthSource::Simulator);
                worst_m = worst_m.max((p[0] - (5.0 + truth)).abs());
            }
        }
        assert!(worst_m < 0.002, "worst error {worst_m} m");
    }

    /// Raw quantised fixes alone would be off by up to half a step (5.5 mm); at rest the filter
    /// converges on the fix itself.
    #[test]
    fn at_rest_the_position_is_the_fix() {
        let mut s = TrueState::new();
        s.handle_local_position(Instant::from_secs_f64(0.0), &local(0.0));
        for i in 0..500 {
            s.handle_fix(Instant::from_secs_f64(i as f64 * 0.02), &fix_at(0.3, 0.0));
        }
        let (p, _) = s.position_ne_m(Instant::from_secs_f64(10.0)).expect("position");
        assert!(p[0].abs() < 1e-6, "{p:?}");
    }

    /// Before any true fix, the estimate is reported as an estimate.
    #[test]
    fn falls_back_to_the_estimate_and_says_so() {
        let mut s = TrueState::new();
        assert!(s.position_ne_m(Instant::from_secs_f64(0.0)).is_none());
        s.handle_local_position(Instant::from_secs_f64(0.0), &local(1.25));
        let (p, src) = s.position_ne_m(Instant::from_secs_f64(0.0)).expect("position");
        assert_eq!(src, TruthSource::Estimate);
        assert!((p[0] - 1.25).abs() < 1e-6);
    }

    /// A gap in the true stream restarts the filter at the next fix instead of integrating a stale
    /// velocity across it.
    #[test]
    fn a_gap_restarts_at_the_next_fix() {
        let mut s = TrueState::new();
        s.handle_local_position(Instant::from_secs_f64(0.0), &local(0.0));
        s.handle_fix(Instant::from_secs_f64(0.0), &fix_at(0.0, 1.0));
        s.handle_fix(Instant::from_secs_f64(3.0), &fix_at(0.5, 0.0));
        let (p, _) = s.position_ne_m(Instant::from_secs_f64(3.0)).expect("position");
        assert!((p[0] - 0.5).abs() < 0.006, "{p:?}");
    }

    /// With the local frame's origin known, the true position lands in that frame exactly, even
    /// when the estimate was 0.4 m off at the moment it would otherwise have been aligned.
    #[test]
    fn the_origin_places_the_truth_exactly_whatever_the_estimate() {
        let origin = GPS_GLOBAL_ORIGIN_DATA {
            latitude: HOME.0 - (2.0 * LAT_E7_PER_M).round() as i32,
            longitude: HOME.1,
            ..Default::default()
        };
        let mut before = TrueState::new();
        let mut after = TrueState::new();
        after.handle_origin(&origin);
        for s in [&mut before, &mut after] {
            s.handle_local_position(Instant::from_secs_f64(0.0), &local(2.4)); // truth: 2.0
            for i in 0..200 {
                s.handle_fix(Instant::from_secs_f64(i as f64 * 0.02), &fix_at(0.0, 0.0));
            }
        }
        before.handle_origin(&origin);
        // the origin is whole degE7 too: 2 m south to within its 1.1 cm step
        let north_of_origin = f64::from(HOME.0 - origin.latitude) / LAT_E7_PER_M;
        assert!((north_of_origin - 2.0).abs() < 0.006);
        for s in [&before, &after] {
            assert!(s.has_origin());
            let (p, src) = s.position_ne_m(Instant::from_secs_f64(4.0)).expect("position");
            assert_eq!(src, TruthSource::Simulator);
            assert!((p[0] - north_of_origin).abs() < 1e-6 && p[1].abs() < 1e-6, "{p:?}");
        }
        // an origin of zeros is no origin
        let mut s = TrueState::new();
        s.handle_origin(&GPS_GLOBAL_ORIGIN_DATA::default());
        assert!(!s.has_origin());
    }

    #[test]
    fn hil_state_quaternion_yaw_and_velocity() {
        let half = std::f32::consts::FRAC_PI_4; // yaw 90 degrees: q = (cos 45, 0, 0, sin 45)
        let m = HIL_STATE_QUATERNION_DATA {
            attitude_quaternion: [half.cos(), 0.0, 0.0, half.sin()],
            lat: HOME.0,
            lon: HOME.1,
            vx: 25,
            vy: -10,
            ..Default::default()
        };
        let fix = TrueFix::from_hil_state(&m).expect("fix");
        assert!((fix.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(fix.velocity_ne_m_s, [0.25, -0.1]);
        assert!(TrueFix::from_hil_state(&HIL_STATE_QUATERNION_DATA::default()).is_none());
    }
}
