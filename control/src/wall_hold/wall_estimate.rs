//! What the controller believes about the wall: range estimates accepted or rejected (quality,
//! the wall filter's gate), the last accepted one, the latched plausibility verdict, and the wall
//! the latest readings put in the current frame whether the gate took them or not (the range
//! guard: `range_wall_m`).

use std::collections::VecDeque;

use propsonar_time::{Duration, Instant};

use crate::config::ControllerConfig;
use crate::events::{ControlEvent, EventQueue, RejectReason};
use crate::inputs::RangeSample;
use crate::plausibility::{Implausible, PlausibilityMonitor, PlausibilityParams};
use crate::wall_filter::{WallFilter, WallFilterParams, WallUpdate};
use propsonar_time::duration_from_secs_f64;

/// Smallest measurement std the wall filter will believe (m): 1 mm, the DISTANCE_SENSOR cm field's
/// resolution is coarser than this anyway.
const MIN_MEASUREMENT_STD_M: f64 = 0.001;

/// Readings the range guard looks at: the wall it believes is the median of these many newest
/// readings, so one confident outlier (near or far) cannot move it, while a real approach is acted
/// on one reading late.
const RANGE_GUARD_READINGS: usize = 3;

/// Latest accepted range measurement, as used by the safety layer and the paper law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AcceptedRange {
    pub(crate) at: Instant,
    pub(crate) distance_m: f64,
    /// Odometry forward coordinate the measurement belongs to (m), when known.
    pub(crate) forward_m: Option<f64>,
}

/// Where the vehicle was when an estimate's audio was taken, as the odometry knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RangeContext {
    /// Forward coordinate at the estimate's time (now - sensor latency), if known (m).
    pub(crate) forward_m: Option<f64>,
    /// LOCAL_POSITION_NED is fresh enough for the plausibility test.
    pub(crate) odometry_fresh: bool,
    /// Speed along the wall normal (m/s).
    pub(crate) speed_m_s: f64,
}

/// An estimate that was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Accepted {
    /// The wall filter restarted from it (tracking law): the law's reference is void.
    pub(crate) reacquired: bool,
}

/// Wall filter, plausibility monitor and the last accepted estimate.
#[derive(Debug)]
pub(crate) struct WallEstimate {
    min_quality: u8,
    measurement_std_m: f64,
    /// The tracking law flies on the filter: outliers are rejected, and an estimate without
    /// odometry is not used.
    tracking: bool,
    filter: WallFilter,
    plausibility: PlausibilityMonitor,
    implausible: Option<Implausible>,
    accepted: Option<AcceptedRange>,
    /// The newest readings as wall coordinates (time, forward at the reading + distance), gated
    /// or not: the frame the odometry is in right now, whatever it was when the filter learnt.
    recent_walls: VecDeque<(Instant, f64)>,
}

impl WallEstimate {
    pub(crate) fn new(config: &ControllerConfig, tracking: bool) -> Self {
        let filter = WallFilter::new(WallFilterParams {
            process_noise_m2_s: config.wall_process_noise_m2_s,
            gate_sigma: config.gate_sigma,
            gate_floor_m: config.gate_floor_m,
            reacquire_after: config.reacquire_after,
        });
        let plausibility = PlausibilityMonitor::new(PlausibilityParams {
            window: duration_from_secs_f64(config.plausibility_window_s),
            sigma: config.plausibility_sigma,
            floor_m: config.plausibility_floor_m,
            position_noise_m: config.position_noise_m,
            min_samples: config.plausibility_min_samples,
            warmup: duration_from_secs_f64(config.plausibility_warmup_s),
            latency_uncertainty_s: config.latency_uncertainty_s,
        });
        WallEstimate {
            min_quality: config.min_quality,
            measurement_std_m: config.measurement_std_m,
            tracking,
            filter,
            plausibility,
            implausible: None,
            accepted: None,
            recent_walls: VecDeque::with_capacity(RANGE_GUARD_READINGS),
        }
    }

    /// A new wall axis: the wall coordinate, the plausibility window and the last estimate are
    /// void (the verdict stays latched).
    pub(crate) fn reset(&mut self) {
        self.filter.reset();
        self.plausibility.reset();
        self.accepted = None;
        self.recent_walls.clear();
    }

    /// One estimate: rejected when not finite, of low quality, or (tracking) an outlier or
    /// without odometry; otherwise fused, offered to the plausibility test and kept.
    pub(crate) fn handle_range(
        &mut self,
        now: Instant,
        sample: RangeSample,
        context: RangeContext,
        events: &mut EventQueue,
    ) -> Option<Accepted> {
        if !sample.distance_m.is_finite() {
            events.push(now, ControlEvent::EstimateRejected(RejectReason::NotFinite));
            return None;
        }
        if sample.quality < self.min_quality {
            let reason = RejectReason::LowQuality { quality: sample.quality };
            events.push(now, ControlEvent::EstimateRejected(reason));
            return None;
        }
        if self.tracking && context.forward_m.is_none() {
            // Without odometry there is nothing to fuse with; the estimate is not used.
            return None;
        }
        let mut reacquired = false;
        if let Some(forward_m) = context.forward_m {
            if self.recent_walls.len() == RANGE_GUARD_READINGS {
                self.recent_walls.pop_front();
            }
            self.recent_walls.push_back((now, forward_m + sample.distance_m));
            // The wall filter runs for both laws: the tracking law flies on it, and its gate keeps
            // outliers out of the plausibility window either way.
            let std_m = self.measurement_std_m.max(MIN_MEASUREMENT_STD_M);
            let variance_m2 = sample
                .variance_m2
                .filter(|v| v.is_finite() && *v > 0.0)
                .unwrap_or(std_m * std_m)
                .max(MIN_MEASUREMENT_STD_M * MIN_MEASUREMENT_STD_M);
            let wall_measured_m = forward_m + sample.distance_m;
            match self.filter.update(now, wall_measured_m, variance_m2) {
                WallUpdate::Rejected { innovation_m } if self.tracking => {
                    let reason = RejectReason::Outlier { innovation_m };
                    events.push(now, ControlEvent::EstimateRejected(reason));
                    return None;
                }
                WallUpdate::Rejected { .. } => {}
                update => {
                    if update == WallUpdate::Reacquired && self.tracking {
                        let wall_forward_m = wall_measured_m;
                        events.push(now, ControlEvent::WallReacquired { wall_forward_m });
                        reacquired = true;
                    }
                    // a reacquired wall is offered too: a jump is a drift as well
                    if context.odometry_fresh {
                        self.check_plausibility(now, wall_measured_m, variance_m2, context, events);
                    }
                }
            }
        }
        self.accepted = Some(AcceptedRange {
            at: now,
            distance_m: sample.distance_m,
            forward_m: context.forward_m,
        });
        Some(Accepted { reacquired })
    }

    fn check_plausibility(
        &mut self,
        now: Instant,
        wall_measured_m: f64,
        variance_m2: f64,
        context: RangeContext,
        events: &mut EventQueue,
    ) {
        if self.implausible.is_some() {
            return;
        }
        let verdict = self.plausibility.offer(now, wall_measured_m, variance_m2, context.speed_m_s);
        if let Some(verdict) = verdict {
            self.implausible = Some(verdict);
            let (drift_m, bound_m) = (verdict.drift_m, verdict.bound_m);
            events.push(now, ControlEvent::SensorImplausible { drift_m, bound_m });
        }
    }

    pub(crate) fn accepted(&self) -> Option<AcceptedRange> {
        self.accepted
    }

    pub(crate) fn implausible(&self) -> Option<Implausible> {
        self.implausible
    }

    pub(crate) fn plausibility_peak(&self) -> (f64, Option<Instant>) {
        (self.plausibility.peak_ratio(), self.plausibility.peak_at())
    }

    /// The wall filter's forward coordinate of the wall at `now` (m).
    pub(crate) fn filtered_wall_m(&self, now: Instant) -> Option<f64> {
        self.filter.wall_m(now).map(|(w, _)| w)
    }

    /// The last accepted raw measurement as a wall coordinate.
    pub(crate) fn raw_wall_m(&self) -> Option<f64> {
        self.accepted.and_then(|a| a.forward_m.map(|f| f + a.distance_m))
    }

    /// The wall coordinate the safety layer trusts: the nearer of the gated wall filter and the
    /// last accepted raw measurement, for both laws (the paper law flies on raw estimates, but a
    /// confident outlier must not move its minimum-distance limit beyond the gated wall).
    pub(crate) fn safe_wall_m(&self, now: Instant) -> Option<f64> {
        match (self.raw_wall_m(), self.filtered_wall_m(now)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The wall the newest readings say is there, in the odometry's frame of now: the median of
    /// the last [`RANGE_GUARD_READINGS`] readings (gate-rejected ones and those after an
    /// implausible verdict included), when all of them are younger than `max_age`. The wall filter
    /// learns slowly and an implausible verdict stops trusting it; this follows the frame at the
    /// readings' pace, so a position estimate that jumps or wanders moves it with the vehicle's own
    /// estimate, and a command relative to it is a command relative to the range.
    pub(crate) fn range_wall_m(&self, now: Instant, max_age: Duration) -> Option<f64> {
        if self.recent_walls.len() < RANGE_GUARD_READINGS
            || self.recent_walls.iter().any(|&(t, _)| now - t > max_age)
        {
            return None;
        }
        let mut walls = [0.0; RANGE_GUARD_READINGS];
        walls.iter_mut().zip(&self.recent_walls).for_each(|(w, &(_, wall_m))| *w = wall_m);
        walls.sort_by(f64::total_cmp);
        Some(walls[RANGE_GUARD_READINGS / 2])
    }

    /// The wall the setpoint's commanded distance is reported against: the one the law flies on
    /// (tracking: the nearer of filter and raw; paper: the raw estimate).
    pub(crate) fn reported_wall_m(&self, now: Instant) -> Option<f64> {
        if self.tracking {
            self.safe_wall_m(now)
        } else {
            self.raw_wall_m()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEADY: RangeContext =
        RangeContext { forward_m: Some(1.0), odometry_fresh: true, speed_m_s: 0.0 };

    fn sample(distance_m: f64, quality: u8) -> RangeSample {
        RangeSample { distance_m, quality, variance_m2: None }
    }

    fn drain(events: &mut EventQueue) -> Vec<ControlEvent> {
        std::iter::from_fn(|| events.pop()).map(|e| e.event).collect()
    }

    #[test]
    fn tracking_rejects_bad_estimates_and_reacquires_a_moved_wall() {
        let config = ControllerConfig::default();
        let mut w = WallEstimate::new(&config, true);
        let mut events = EventQueue::default();
        let t = |i: u64| Instant::from_millis(50 * i);
        assert_eq!(w.handle_range(t(0), sample(f64::NAN, 90), STEADY, &mut events), None);
        assert_eq!(w.handle_range(t(0), sample(0.5, 5), STEADY, &mut events), None);
        let no_odometry = RangeContext { forward_m: None, ..STEADY };
        assert_eq!(w.handle_range(t(0), sample(0.5, 90), no_odometry, &mut events), None);
        assert_eq!(w.accepted(), None);
        for i in 0..20 {
            assert!(w.handle_range(t(i), sample(0.5, 90), STEADY, &mut events).is_some());
        }
        assert_eq!(w.safe_wall_m(t(20)), Some(1.5));
        // the wall "moves" 0.4 m: outliers until the filter gives in and restarts from it
        let mut outcomes = Vec::new();
        for i in 20..20 + u64::from(config.reacquire_after) {
            outcomes.push(w.handle_range(t(i), sample(0.9, 90), STEADY, &mut events));
        }
        assert!(outcomes[..outcomes.len() - 1].iter().all(Option::is_none), "{outcomes:?}");
        assert_eq!(outcomes.last(), Some(&Some(Accepted { reacquired: true })));
        let evs = drain(&mut events);
        assert_eq!(evs[0], ControlEvent::EstimateRejected(RejectReason::NotFinite));
        assert_eq!(evs[1], ControlEvent::EstimateRejected(RejectReason::LowQuality { quality: 5 }));
        assert!(evs.iter().any(|e| matches!(e, ControlEvent::WallReacquired { .. })), "{evs:?}");
        w.reset();
        assert_eq!((w.accepted(), w.safe_wall_m(t(30))), (None, None));
    }

    #[test]
    fn the_paper_law_keeps_raw_estimates_and_a_creep_latches_implausible() {
        let mut w = WallEstimate::new(&ControllerConfig::default(), false);
        let mut events = EventQueue::default();
        let no_odometry = RangeContext { forward_m: None, ..STEADY };
        let kept = w.handle_range(Instant::ZERO, sample(0.5, 90), no_odometry, &mut events);
        assert_eq!(kept, Some(Accepted { reacquired: false }), "paper: used without odometry");
        assert_eq!((w.raw_wall_m(), w.reported_wall_m(Instant::ZERO)), (None, None));
        for i in 0..400u64 {
            let creep_m = 0.05 * (i as f64 / 20.0 - 5.0).max(0.0);
            w.handle_range(
                Instant::from_millis(50 * i),
                sample(0.5 + creep_m, 90),
                STEADY,
                &mut events,
            );
        }
        assert!(w.implausible().is_some(), "a 5 cm/s creep is implausible");
        assert_eq!(
            drain(&mut events)
                .iter()
                .filter(|e| matches!(e, ControlEvent::SensorImplausible { .. }))
                .count(),
            1,
            "the verdict is latched and raised once"
        );
        assert!(w.plausibility_peak().0 > 1.0);
    }
}
