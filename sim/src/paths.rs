//! Image-source enumeration: every (emitter, reflection sequence, microphone) path, reduced to a
//! closed form of the wall distance so the renderer evaluates one square root per sample.
//!
//! The vehicle moves only along x, so for any path the separation between the (image) source at
//! emission and the mic at reception is `(a + be * d_emit + d_recv, lateral)`, with `lateral`
//! constant: r = sqrt((a + be d_e + d_r)^2 + c).

use crate::scene::{Plane, Reflection};

/// One reflecting plane in the wall frame, the main wall included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflector {
    /// Normal axis (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// Plane coordinate along the axis.
    pub coordinate_m: f64,
    /// How it reflects.
    pub reflection: Reflection,
}

impl From<&Plane> for Reflector {
    fn from(p: &Plane) -> Self {
        Self { axis: p.axis_index(), coordinate_m: p.coordinate_m, reflection: p.reflection }
    }
}

/// The main wall: plane x = 0 of the wall frame.
pub fn main_wall(reflection: Reflection) -> Reflector {
    Reflector { axis: 0, coordinate_m: 0.0, reflection }
}

/// The reflection sequences up to `order` (indices into `reflectors`): the direct path, every
/// plane, and for order 2 every ordered pair of different planes, where a perpendicular pair
/// gives one image (both orders coincide) and a parallel pair two.
pub fn reflection_sequences(reflectors: &[Reflector], order: usize) -> Vec<Vec<usize>> {
    let mut seqs = vec![Vec::new()];
    if order >= 1 {
        seqs.extend((0..reflectors.len()).map(|i| vec![i]));
    }
    if order >= 2 {
        for i in 0..reflectors.len() {
            for j in 0..reflectors.len() {
                let parallel = reflectors[i].axis == reflectors[j].axis;
                if i != j && (parallel || i < j) {
                    seqs.push(vec![i, j]);
                }
            }
        }
    }
    seqs
}

/// A path's geometry in closed form (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathGeometry {
    /// Constant part of the x separation (m).
    pub a: f64,
    /// Coefficient of the wall distance at emission (-1, 0 or +1).
    pub be: f64,
    /// Squared lateral (y, z) separation (m^2).
    pub c: f64,
}

impl PathGeometry {
    /// Path length for wall distance `d_emit` at emission and `d_recv` at reception.
    #[inline]
    pub fn length_m(&self, d_emit: f64, d_recv: f64) -> f64 {
        let x = self.a + self.be * d_emit + d_recv;
        (x * x + self.c).sqrt()
    }
}

/// Geometry of the path from an emitter to a mic via `sequence`. `mounted` emitters have their
/// `position_m` in the body frame (they move with the vehicle); others in the wall frame.
pub fn path_geometry(
    position_m: [f64; 3],
    mounted: bool,
    mic_m: [f64; 3],
    sequence: &[usize],
    reflectors: &[Reflector],
) -> PathGeometry {
    // Image x = sign * q_x + shift; y and z are reflected numerically (they don't move).
    let (mut sign, mut shift) = (1.0, 0.0);
    let mut yz = [position_m[1], position_m[2]];
    for &i in sequence {
        let r = &reflectors[i];
        if r.axis == 0 {
            sign = -sign;
            shift = 2.0 * r.coordinate_m - shift;
        } else {
            let k = r.axis - 1;
            yz[k] = 2.0 * r.coordinate_m - yz[k];
        }
    }
    // Body point p has wall-frame x = p_x - d; mic x = m_x - d_recv.
    let (a, be) = if mounted {
        (sign * position_m[0] + shift - mic_m[0], -sign)
    } else {
        (sign * position_m[0] + shift - mic_m[0], 0.0)
    };
    let c = (yz[0] - mic_m[1]).powi(2) + (yz[1] - mic_m[2]).powi(2);
    PathGeometry { a, be, c }
}
