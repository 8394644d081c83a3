//! The simulator's truth that several simulated nodes read: the true wall distance over the last
//! second (for a sensor's frame), the vehicle's speed and whether the autopilot flies for us.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// How much distance history is kept (s): longer than any sensor frame.
const HISTORY_S: f64 = 1.0;

/// Distance history for the sensors' frames.
#[derive(Debug, Default)]
struct Track {
    samples: VecDeque<(f64, f64)>,
}

impl Track {
    fn push(&mut self, t: f64, d: f64) {
        self.samples.push_back((t, d));
        while self.samples.len() > 2 && self.samples[1].0 < t - HISTORY_S {
            self.samples.pop_front();
        }
    }

    /// Linear interpolation at `t`; the last value after the end, 0 before any sample.
    fn at(&self, t: f64) -> f64 {
        let mut prev = None;
        for &(ti, di) in &self.samples {
            if ti >= t {
                return match prev {
                    Some((t0, d0)) if ti > t0 => d0 + (di - d0) * (t - t0) / (ti - t0),
                    _ => di,
                };
            }
            prev = Some((ti, di));
        }
        prev.map_or(0.0, |p| p.1)
    }
}

#[derive(Debug, Default)]
struct State {
    track: Track,
    speed_m_s: f64,
    in_companion_mode: bool,
}

/// A shared handle: the vehicle node writes it after each physics step, the sensor, forger and
/// companion nodes of the same world read it. Cloning shares.
#[derive(Debug, Clone, Default)]
pub struct WallTruth {
    state: Arc<Mutex<State>>,
}

impl WallTruth {
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // a panic elsewhere cannot leave this plain data half-written: use it anyway
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The truth at `t_s`.
    pub fn publish(&self, t_s: f64, distance_m: f64, speed_m_s: f64, in_companion_mode: bool) {
        let mut s = self.lock();
        s.track.push(t_s, distance_m);
        s.speed_m_s = speed_m_s;
        s.in_companion_mode = in_companion_mode;
    }

    /// True wall distance at `t_s` (interpolated; 0 before anything was published).
    pub fn distance_at_m(&self, t_s: f64) -> f64 {
        self.lock().track.at(t_s)
    }

    /// The latest true wall distance, if any was published.
    pub fn distance_m(&self) -> Option<f64> {
        self.lock().track.samples.back().map(|s| s.1)
    }

    pub fn speed_m_s(&self) -> f64 {
        self.lock().speed_m_s
    }

    /// True while the autopilot is in the companion's mode (GUIDED / OFFBOARD).
    pub fn in_companion_mode(&self) -> bool {
        self.lock().in_companion_mode
    }
}
