//! Tilted walls: the vehicle turned against the room so that the main wall's normal, seen from the
//! body, points at a given azimuth and elevation. The renderer keeps its wall at x = 0 of the wall
//! frame (and its closed-form paths); what turns is everything mounted on the vehicle (mics,
//! propellers, actuator), so floor and ceiling stay level for a pure azimuth and tilt with the
//! vehicle for an elevation (a pitched vehicle in front of a vertical wall).

use crate::scene::Scene;

/// Rows of the rotation that takes body vectors into the wall frame when the wall's normal is the
/// body unit vector `normal`: row 0 = `normal` (so the normal maps to +x), row 1 = z x normal
/// normalised (horizontal), row 2 = row 0 x row 1 (a right-handed frame; +z for a level normal).
pub fn body_to_wall(normal: [f64; 3]) -> [[f64; 3]; 3] {
    let n = unit(normal);
    let e2 = unit(cross([0.0, 0.0, 1.0], n));
    let e3 = cross(n, e2);
    [n, e2, e3]
}

/// FRD unit vector at azimuth `az_rad` (+ right) and elevation `el_rad` (+ up) from +x (the
/// convention of `propsonar_dsp::array::direction_from_angles`).
pub fn direction(az_rad: f64, el_rad: f64) -> [f64; 3] {
    [el_rad.cos() * az_rad.cos(), el_rad.cos() * az_rad.sin(), -el_rad.sin()]
}

impl Scene {
    /// This scene with the main wall's normal at (`az_rad`, `el_rad`) in the body frame: the
    /// mounted positions are turned into the wall frame by [`body_to_wall`], so the wall's
    /// distance from the array centre (the body origin) along its normal stays the commanded one.
    /// The minimum wall distance is raised to what the turned vehicle needs.
    pub fn facing_wall_at(mut self, az_rad: f64, el_rad: f64) -> Self {
        let r = body_to_wall(direction(az_rad, el_rad));
        let turn = |p: [f64; 3]| [dot(r[0], p), dot(r[1], p), dot(r[2], p)];
        for m in &mut self.mics {
            m.position_m = turn(m.position_m);
        }
        for s in &mut self.sources {
            s.position_m = turn(s.position_m);
        }
        if let Some(a) = &mut self.actuator {
            a.position_m = turn(a.position_m);
        }
        let front = self.geometry().front_extent_m() + 0.002;
        self.wall_distance_range_m.0 = self.wall_distance_range_m.0.max(front);
        self
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        a.map(|v| v / n)
    } else {
        [1.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::PropellerSound;

    #[test]
    fn the_rotation_is_orthonormal_and_takes_the_normal_to_x() {
        for (az, el) in [(0.0f64, 0.0f64), (30.0, 0.0), (-45.0, 20.0), (10.0, -30.0)] {
            let n = direction(az.to_radians(), el.to_radians());
            let r = body_to_wall(n);
            for i in 0..3 {
                for j in 0..3 {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((dot(r[i], r[j]) - want).abs() < 1e-12, "az {az} el {el} ({i},{j})");
                }
            }
            // det = +1 (right-handed): row0 . (row1 x row2) = 1.
            assert!((dot(r[0], cross(r[1], r[2])) - 1.0).abs() < 1e-12);
            let back = [dot(r[0], n), dot(r[1], n), dot(r[2], n)];
            assert!(
                (back[0] - 1.0).abs() < 1e-12 && back[1].abs() < 1e-12 && back[2].abs() < 1e-12
            );
        }
        // A level normal keeps z: the floor stays below.
        assert_eq!(body_to_wall(direction(0.5, 0.0))[2], [0.0, 0.0, 1.0]);
    }

    #[test]
    fn turning_moves_the_mounted_positions_only_and_keeps_distances() {
        let scene = Scene::paper_vehicle(&PropellerSound::White);
        let turned = scene.clone().facing_wall_at(30f64.to_radians(), 0.0);
        let n = direction(30f64.to_radians(), 0.0);
        for (a, b) in scene.sources.iter().zip(&turned.sources) {
            // The wall-frame x of the turned point is the body point's projection on the normal.
            assert!((b.position_m[0] - dot(a.position_m, n)).abs() < 1e-12);
            assert!(
                (dot(a.position_m, a.position_m) - dot(b.position_m, b.position_m)).abs() < 1e-12
            );
        }
        assert_eq!(turned.planes, scene.planes);
        assert_eq!(turned.ambient, scene.ambient);
        assert!(turned.wall_distance_range_m.0 >= scene.wall_distance_range_m.0);
    }
}
