//! Free-field calibration: with no wall in range, average the delay series over a number of
//! frames; the mean (the airframe's own reflections and the direct-path leakage) is then
//! subtracted by the estimator from every later frame, and persisted.

/// Frames skipped after the start so the estimator's CSD average holds only free-field audio
/// (the estimator is reset at the start; its average needs csd_frames frames to fill).
pub const SETTLE_EXTRA_FRAMES: u32 = 2;
/// Frames averaged: ~3 s at the default rate, enough to average out the propeller noise.
pub const DEFAULT_FRAMES: u32 = 64;
/// Longest series handled: half the largest firmware frame (2048).
pub const MAX_SERIES_LEN: usize = 1024;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationState {
    Idle,
    /// Skipping `settle` more frames, then averaging `remaining` more.
    Running {
        settle: u32,
        remaining: u32,
        total: u32,
    },
}

/// Accumulates the mean delay series.
#[derive(Debug)]
pub struct Calibration {
    state: CalibrationState,
    sum: [f32; MAX_SERIES_LEN],
    len: usize,
    count: u32,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration { state: CalibrationState::Idle, sum: [0.0; MAX_SERIES_LEN], len: 0, count: 0 }
    }
}

impl Calibration {
    pub fn state(&self) -> CalibrationState {
        self.state
    }

    pub fn is_running(&self) -> bool {
        self.state != CalibrationState::Idle
    }

    /// Starts over: `settle_frames` frames are ignored, then `frames` are averaged.
    pub fn start(&mut self, settle_frames: u32, frames: u32) {
        self.state = CalibrationState::Running {
            settle: settle_frames,
            remaining: frames.max(1),
            total: frames.max(1),
        };
        self.len = 0;
        self.count = 0;
    }

    pub fn cancel(&mut self) {
        self.state = CalibrationState::Idle;
    }

    /// Percent done (for COMMAND_ACK progress).
    pub fn progress_percent(&self) -> u8 {
        match self.state {
            CalibrationState::Idle => 100,
            CalibrationState::Running { remaining, total, .. } => {
                (100 * (total - remaining) / total) as u8
            }
        }
    }

    /// Feeds one frame's delay series; returns the mean series when the last frame is in.
    pub fn on_series(&mut self, series: &[f32]) -> Option<&[f32]> {
        let CalibrationState::Running { settle, remaining, total } = self.state else {
            return None;
        };
        if settle > 0 {
            self.state = CalibrationState::Running { settle: settle - 1, remaining, total };
            return None;
        }
        let n = series.len().min(MAX_SERIES_LEN);
        if self.count == 0 || n != self.len {
            self.sum[..n].fill(0.0);
            self.len = n;
            self.count = 0;
        }
        for (s, &v) in self.sum[..n].iter_mut().zip(series) {
            *s += v;
        }
        self.count += 1;
        if remaining > 1 {
            self.state = CalibrationState::Running { settle: 0, remaining: remaining - 1, total };
            return None;
        }
        let inv = 1.0 / self.count as f32;
        for s in &mut self.sum[..n] {
            *s *= inv;
        }
        self.state = CalibrationState::Idle;
        Some(&self.sum[..n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_after_settling() {
        let mut c = Calibration::default();
        c.start(2, 3);
        assert!(c.is_running());
        assert!(c.on_series(&[100.0; 4]).is_none()); // settling
        assert!(c.on_series(&[100.0; 4]).is_none());
        assert_eq!(c.progress_percent(), 0);
        assert!(c.on_series(&[1.0, 2.0, 3.0, 4.0]).is_none());
        assert_eq!(c.progress_percent(), 33);
        assert!(c.on_series(&[3.0, 2.0, 1.0, 0.0]).is_none());
        let mean = c.on_series(&[2.0, 2.0, 2.0, 2.0]).expect("done").to_vec();
        assert_eq!(mean, vec![2.0, 2.0, 2.0, 2.0]);
        assert!(!c.is_running());
        assert!(c.on_series(&[9.0; 4]).is_none(), "idle ignores frames");
    }
}
