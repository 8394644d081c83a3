//! From what the scan measured (the echo's arrival direction and lag at the array centre) to the
//! wall plane (unit normal and distance): the inverse of [`ArrayGeometry::echo`]. The images of
//! propellers behind and beside the array arrive from slightly off the normal (and later than
//! 2d/c less their offset), so the normal is found by a fixed-point iteration on that model.

use super::geometry::{add, norm, normalise, scale, sub, ArrayGeometry};

/// Fixed-point steps: the map from normal to arrival direction is close to the identity (the
/// offsets are a few degrees), so each step shrinks the error by that factor; 64 steps end far below
/// f32 resolution for any wall inside the fan (near walls, 0.1 m, converge slowest).
const FIT_STEPS: usize = 64;

/// A wall plane: {x : normal . (x - centre) = distance_m}.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallPlane {
    pub normal: [f32; 3],
    pub distance_m: f32,
}

/// The wall whose echo arrives from `arrival` (unit vector) with lag `delay_s`.
pub fn fit_wall(geometry: &ArrayGeometry, arrival: [f32; 3], delay_s: f32) -> WallPlane {
    let arrival = normalise(arrival);
    let mut normal = arrival;
    let mut distance_m = geometry.distance_from_delay_m(normal, delay_s);
    for _ in 0..FIT_STEPS {
        let predicted = geometry.echo(normal, distance_m).direction;
        let next = normalise(add(normal, sub(arrival, predicted)));
        let moved = norm(sub(next, normal));
        normal = next;
        distance_m = geometry.distance_from_delay_m(normal, delay_s);
        if moved < 1e-7 {
            break;
        }
    }
    WallPlane { normal, distance_m }
}

/// d distance / d lag at `delay_s` along `normal` (m/s), by a central difference of one microsecond.
pub fn distance_slope(geometry: &ArrayGeometry, normal: [f32; 3], delay_s: f32) -> f32 {
    const STEP_S: f32 = 1e-6;
    let up = geometry.distance_from_delay_m(normal, delay_s + STEP_S);
    let down = geometry.distance_from_delay_m(normal, (delay_s - STEP_S).max(0.0));
    (up - down) / (2.0 * STEP_S)
}

/// `normal` scaled to the plane's closest point (for reports).
pub fn foot_point(plane: &WallPlane) -> [f32; 3] {
    scale(plane.normal, plane.distance_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::geometry::direction_from_angles;
    use crate::geometry::Geometry;

    #[test]
    fn the_fit_inverts_the_echo_model_over_the_fan() {
        let g = ArrayGeometry::from(&Geometry::paper_vehicle());
        for az in [-45.0f32, -20.0, 0.0, 10.0, 45.0] {
            for el in [-30.0f32, 0.0, 15.0] {
                for d in [0.1f32, 0.3, 1.0, 2.0] {
                    let n = direction_from_angles(az.to_radians(), el.to_radians());
                    let echo = g.echo(n, d);
                    let wall = fit_wall(&g, echo.direction, echo.delay_s);
                    let err = norm(sub(wall.normal, n));
                    assert!(err < 1e-4, "az {az} el {el} d {d}: normal off by {err}");
                    assert!((wall.distance_m - d).abs() < 1e-4, "{} vs {d}", wall.distance_m);
                }
            }
        }
        let slope = distance_slope(&g, [1.0, 0.0, 0.0], g.echo([1.0, 0.0, 0.0], 1.0).delay_s);
        // Roughly c / 2 for a far wall.
        assert!((slope / (g.sound_speed_m_s / 2.0) - 1.0).abs() < 0.1, "slope {slope}");
        assert_eq!(
            foot_point(&WallPlane { normal: [0.0, 1.0, 0.0], distance_m: 2.0 }),
            [0.0, 2.0, 0.0]
        );
    }
}
