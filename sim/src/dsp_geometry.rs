//! Conversions between the simulator's [`VehicleGeometry`] (f64, any number of mics) and the
//! estimator's `propsonar_dsp::Geometry` (f32, two mics, at most `MAX_PROPELLERS` propellers),
//! the one geometry type geometry files are read into (`propsonar_dsp::geometry_file`).

use propsonar_dsp::{Geometry, MAX_PROPELLERS};

use crate::error::SimError;
use crate::geometry::VehicleGeometry;

impl From<&Geometry> for VehicleGeometry {
    /// Widens each f32 through its shortest decimal form, so a file's `0.0075` is the f64 0.0075
    /// the simulator always rendered with (not 0.007499999832...).
    fn from(g: &Geometry) -> Self {
        let widen = |p: &[f32; 3]| p.map(widen_decimal);
        Self {
            sound_speed_m_s: widen_decimal(g.sound_speed_m_s),
            mics: g.mics.iter().map(widen).collect(),
            propellers: g.propellers.iter().map(widen).collect(),
        }
    }
}

/// `v` as the f64 nearest to its shortest round-trip decimal (finite values; others as they are).
fn widen_decimal(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

impl TryFrom<&VehicleGeometry> for Geometry {
    type Error = SimError;

    /// Fails unless there are exactly two mics and 1..=MAX_PROPELLERS propellers.
    fn try_from(v: &VehicleGeometry) -> Result<Self, SimError> {
        let narrow = |p: &[f64; 3]| p.map(|c| c as f32);
        if v.mics.len() != 2 {
            return Err(SimError::InvalidScene(format!(
                "the estimator needs exactly 2 mics, the geometry has {}",
                v.mics.len()
            )));
        }
        let mut propellers = heapless::Vec::new();
        for p in &v.propellers {
            propellers.push(narrow(p)).map_err(|_| {
                SimError::InvalidScene(format!(
                    "the estimator takes at most {MAX_PROPELLERS} propellers, the geometry has {}",
                    v.propellers.len()
                ))
            })?;
        }
        Ok(Geometry {
            sound_speed_m_s: v.sound_speed_m_s as f32,
            mics: [narrow(&v.mics[0]), narrow(&v.mics[1])],
            propellers,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_vehicles_agree() {
        let ours = VehicleGeometry::paper_vehicle();
        let theirs = Geometry::paper_vehicle();
        assert_eq!(Geometry::try_from(&ours).expect("2 mics, 4 props"), theirs);
        let back = VehicleGeometry::from(&theirs);
        for (a, b) in back.propellers.iter().zip(&ours.propellers) {
            assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6));
        }
    }

    #[test]
    fn widening_keeps_the_decimal_a_file_holds() {
        assert_eq!(widen_decimal(0.0075), 0.0075);
        assert_eq!(widen_decimal(-0.3575), -0.3575);
        assert_eq!(widen_decimal(343.0), 343.0);
        assert!(widen_decimal(f32::NAN).is_nan());
        assert_eq!(widen_decimal(f32::INFINITY), f64::INFINITY);
    }

    #[test]
    fn three_mics_do_not_convert() {
        let mut g = VehicleGeometry::paper_vehicle();
        g.mics.push([0.0, 0.01, 0.0]);
        assert!(Geometry::try_from(&g).is_err());
    }
}
