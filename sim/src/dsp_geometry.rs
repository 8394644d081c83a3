//! Conversions between the simulator's [`VehicleGeometry`] (f64, any number of mics) and the
//! estimator's `propsonar_dsp::Geometry` (f32, two mics, at most `MAX_PROPELLERS` propellers).

use propsonar_dsp::{Geometry, MAX_PROPELLERS};

use crate::error::SimError;
use crate::geometry::VehicleGeometry;

impl From<&Geometry> for VehicleGeometry {
    fn from(g: &Geometry) -> Self {
        let widen = |p: &[f32; 3]| p.map(f64::from);
        Self {
            sound_speed_m_s: f64::from(g.sound_speed_m_s),
            mics: g.mics.iter().map(widen).collect(),
            propellers: g.propellers.iter().map(widen).collect(),
        }
    }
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
    fn three_mics_do_not_convert() {
        let mut g = VehicleGeometry::paper_vehicle();
        g.mics.push([0.0, 0.01, 0.0]);
        assert!(Geometry::try_from(&g).is_err());
    }
}
