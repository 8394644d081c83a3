//! Naive references the builders' tests compare against (no closed-form formula of the builders).

/// The distance t in 0..100 m at which `side(t)` (negative before the plane, non-negative
/// after it, increasing along the ray) crosses zero, by bisection; None when it never does.
pub fn ray_crossing(side: impl Fn(f64) -> f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.0, 100.0);
    if side(hi) < 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if side(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}
