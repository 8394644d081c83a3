//! The wall axis (latched from the heading) and the vehicle's odometry along it: the last
//! LOCAL_POSITION_NED, its short extrapolation, and the history that compensates sensor latency.

use std::collections::VecDeque;

use propsonar_time::{Duration, Instant};

use crate::inputs::LocalPosition;

/// Odometry history kept for latency compensation.
const HISTORY: Duration = Duration::from_secs(2);
/// Longest extrapolation of the last LOCAL_POSITION_NED with its velocity.
const MAX_EXTRAPOLATION: Duration = Duration::from_millis(200);
/// A heading change larger than this (rad) re-latches the axis and invalidates the wall.
const RELATCH_YAW_RAD: f64 = 1e-3;

/// The wall-normal axis: `forward` towards the wall, `lateral` to its right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Axis {
    pub(crate) yaw_rad: f64,
    pub(crate) cos: f64,
    pub(crate) sin: f64,
    lateral_anchor_m: f64,
    down_anchor_m: f64,
}

impl Axis {
    fn new(yaw_rad: f64, anchor_ned_m: [f64; 3]) -> Self {
        let (sin, cos) = yaw_rad.sin_cos();
        let mut axis = Axis { yaw_rad, cos, sin, lateral_anchor_m: 0.0, down_anchor_m: 0.0 };
        axis.lateral_anchor_m = axis.lateral(anchor_ned_m);
        axis.down_anchor_m = anchor_ned_m[2];
        axis
    }
    pub(crate) fn forward(&self, ned: [f64; 3]) -> f64 {
        ned[0] * self.cos + ned[1] * self.sin
    }
    fn lateral(&self, ned: [f64; 3]) -> f64 {
        -ned[0] * self.sin + ned[1] * self.cos
    }
    /// LOCAL_NED point at `forward_m` on the anchored line.
    pub(crate) fn point(&self, forward_m: f64) -> [f64; 3] {
        let l = self.lateral_anchor_m;
        [
            forward_m * self.cos - l * self.sin,
            forward_m * self.sin + l * self.cos,
            self.down_anchor_m,
        ]
    }
    /// NED vector -> body (x forward along the axis, y right, z down).
    pub(crate) fn body_from_ned(self, v: [f64; 3]) -> [f64; 3] {
        [self.forward(v), self.lateral(v), v[2]]
    }
}

/// A LOCAL_POSITION_NED and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PositionFix {
    pub(crate) at: Instant,
    pub(crate) fix: LocalPosition,
}

/// Heading, axis and odometry. Methods that may latch the axis return `true` when it changed:
/// the wall coordinate measured on the old axis is then void.
#[derive(Debug, Clone, Default)]
pub(crate) struct Odometry {
    position: Option<PositionFix>,
    yaw_rad: Option<f64>,
    axis: Option<Axis>,
    /// (time, forward coordinate m) of recent fixes.
    history: VecDeque<(Instant, f64)>,
}

impl Odometry {
    pub(crate) fn axis(&self) -> Option<Axis> {
        self.axis
    }

    /// LOCAL_POSITION_NED: latches the axis if the heading is known and no axis is, then records
    /// the fix in the history.
    pub(crate) fn handle_position(&mut self, now: Instant, fix: LocalPosition) -> bool {
        self.position = Some(PositionFix { at: now, fix });
        let mut changed = false;
        if self.axis.is_none() {
            if let Some(yaw) = self.yaw_rad {
                changed = self.latch(yaw, fix.position_ned_m);
            }
        }
        if let Some(axis) = self.axis {
            self.history.push_back((now, axis.forward(fix.position_ned_m)));
            while self.history.front().is_some_and(|&(t, _)| t < now - HISTORY) {
                self.history.pop_front();
            }
        }
        changed
    }

    /// ATTITUDE heading (rad); non-finite headings are ignored.
    pub(crate) fn handle_attitude(&mut self, yaw_rad: f64) -> bool {
        if !yaw_rad.is_finite() {
            return false;
        }
        self.yaw_rad = Some(yaw_rad);
        match (self.axis, self.position) {
            (None, Some(p)) => self.latch(yaw_rad, p.fix.position_ned_m),
            _ => false,
        }
    }

    /// Re-latches the axis from the current heading and position, when both are known (start).
    pub(crate) fn relatch(&mut self) -> bool {
        match (self.position, self.yaw_rad) {
            (Some(p), Some(yaw)) => self.latch(yaw, p.fix.position_ned_m),
            _ => false,
        }
    }

    /// Latches an axis if none is yet: `None` without position, or without heading and axis;
    /// `Some(changed)` otherwise.
    pub(crate) fn ensure_axis(&mut self) -> Option<bool> {
        let p = self.position?;
        if self.axis.is_some() {
            return Some(false);
        }
        let yaw = self.yaw_rad?;
        Some(self.latch(yaw, p.fix.position_ned_m))
    }

    fn latch(&mut self, yaw_rad: f64, anchor_ned_m: [f64; 3]) -> bool {
        let changed = self.axis.is_none_or(|old| (old.yaw_rad - yaw_rad).abs() > RELATCH_YAW_RAD);
        if changed {
            self.history.clear();
        }
        self.axis = Some(Axis::new(yaw_rad, anchor_ned_m));
        changed
    }

    /// How old the last fix is at `now` (`None` without one).
    pub(crate) fn position_age(&self, now: Instant) -> Option<Duration> {
        self.position.map(|p| now - p.at)
    }

    /// The vehicle's speed along the axis (m/s; 0 without fix or axis).
    pub(crate) fn speed_along_axis_m_s(&self) -> f64 {
        match (self.position, self.axis) {
            (Some(p), Some(axis)) => axis.forward(p.fix.velocity_ned_m_s),
            _ => 0.0,
        }
    }

    /// The last fix extrapolated to `now` with its velocity (at most [`MAX_EXTRAPOLATION`]).
    pub(crate) fn position_ned_now(&self, now: Instant) -> [f64; 3] {
        let Some(p) = self.position else { return [0.0; 3] };
        let dt_s = (now - p.at).min(MAX_EXTRAPOLATION).as_secs_f64();
        let mut ned = p.fix.position_ned_m;
        for (x, v) in ned.iter_mut().zip(p.fix.velocity_ned_m_s) {
            *x += v * dt_s;
        }
        ned
    }

    /// The forward coordinate at `now`, extrapolated.
    pub(crate) fn forward_now(&self, now: Instant) -> Option<f64> {
        self.position?;
        Some(self.axis?.forward(self.position_ned_now(now)))
    }

    /// The forward coordinate at `at`, interpolated from the history (the oldest or newest entry
    /// outside it).
    pub(crate) fn forward_at(&self, at: Instant) -> Option<f64> {
        let mut prev: Option<(Instant, f64)> = None;
        for &(t, f) in &self.history {
            if t >= at {
                return Some(match prev {
                    Some((t0, f0)) if t > t0 => {
                        f0 + (f - f0) * (at - t0).as_secs_f64() / (t - t0).as_secs_f64()
                    }
                    _ => f,
                });
            }
            prev = Some((t, f));
        }
        prev.map(|(_, f)| f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fix(north_m: f64, vn: f64) -> LocalPosition {
        LocalPosition { position_ned_m: [north_m, 0.0, -1.0], velocity_ned_m_s: [vn, 0.0, 0.0] }
    }

    #[test]
    fn latches_once_interpolates_the_history_and_caps_extrapolation() {
        let mut o = Odometry::default();
        assert!(!o.handle_position(Instant::ZERO, fix(1.0, 0.0)), "no heading, no axis");
        assert_eq!(o.forward_now(Instant::ZERO), None);
        assert!(o.handle_attitude(0.0), "heading + position latch the axis");
        assert!(!o.handle_attitude(0.5), "an axis stays latched");
        for i in 1..=10u64 {
            assert!(
                !o.handle_position(Instant::from_millis(100 * i), fix(1.0 + 0.1 * i as f64, 1.0))
            );
        }
        let mid = o.forward_at(Instant::from_millis(250)).expect("history");
        assert!((mid - 1.25).abs() < 1e-12, "{mid}");
        assert_eq!(o.forward_at(Instant::from_millis(5_000)), Some(2.0), "newest beyond");
        assert_eq!(o.forward_at(Instant::ZERO), Some(1.1), "oldest before");
        let far = o.forward_now(Instant::from_millis(3_000)).expect("forward");
        assert!((far - 2.2).abs() < 1e-12, "extrapolation capped at 0.2 s: {far}");
        assert_eq!(o.position_age(Instant::from_millis(1_500)), Some(Duration::from_millis(500)));
        assert_eq!(o.speed_along_axis_m_s(), 1.0);
    }

    #[test]
    fn relatching_on_a_new_heading_clears_the_history() {
        let mut o = Odometry::default();
        o.handle_attitude(0.0);
        o.handle_position(Instant::ZERO, fix(1.0, 0.0));
        assert_eq!(o.ensure_axis(), Some(false));
        assert!(!o.relatch(), "same heading: the axis is kept");
        o.handle_attitude(0.3);
        assert!(o.relatch(), "new heading: new axis");
        assert_eq!(o.forward_at(Instant::ZERO), None, "history cleared");
        assert!(Odometry::default().ensure_axis().is_none());
    }
}
