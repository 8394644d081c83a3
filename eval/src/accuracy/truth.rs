//! The ground-truth sidecar of a simulated WAV: `<name>.truth.csv` next to `<name>.wav`, with
//! header `time_s,distance_m` (wall distance from the array centre), one row per 10 ms.

use std::path::{Path, PathBuf};

/// Header line of a truth file.
pub const TRUTH_HEADER: &str = "time_s,distance_m";
/// Spacing of the rows `propsonar simulate` writes (s).
pub const TRUTH_STEP_S: f64 = 0.01;

/// The sidecar path for a WAV: the extension replaced by `truth.csv`.
pub fn truth_path_for(wav: &Path) -> PathBuf {
    wav.with_extension("truth.csv")
}

/// Ground truth: (time, distance) samples, sorted by time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Truth {
    /// (time_s, distance_m).
    pub points: Vec<(f64, f64)>,
}

impl Truth {
    /// Samples `distance_m(t)` every [`TRUTH_STEP_S`] over `duration_s`.
    pub fn sample(duration_s: f64, distance_m: impl Fn(f64) -> f64) -> Self {
        let n = (duration_s / TRUTH_STEP_S).round() as usize;
        Self {
            points: (0..=n)
                .map(|i| (i as f64 * TRUTH_STEP_S, distance_m(i as f64 * TRUTH_STEP_S)))
                .collect(),
        }
    }

    /// Distance at `t_s` (the latest sample at or before it: a step stays a step).
    pub fn distance_at(&self, t_s: f64) -> Option<f64> {
        let i = self.points.partition_point(|p| p.0 <= t_s + 1e-9);
        match i {
            0 => self.points.first().map(|p| p.1),
            _ => Some(self.points[i - 1].1),
        }
    }

    /// CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(TRUTH_HEADER);
        s.push('\n');
        for (t, d) in &self.points {
            s += &format!("{t:.4},{d:.6}\n");
        }
        s
    }

    /// Parses CSV text as written by [`Truth::to_csv`]; the error names the line.
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        if lines.next().map(str::trim) != Some(TRUTH_HEADER) {
            return Err(format!("first line must be `{TRUTH_HEADER}`"));
        }
        let mut points = Vec::new();
        for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let mut it = line.split(',').map(|v| v.trim().parse::<f64>());
            match (it.next(), it.next(), it.next()) {
                (Some(Ok(t)), Some(Ok(d)), None) if t.is_finite() && d.is_finite() => {
                    points.push((t, d))
                }
                _ => return Err(format!("line {}: expected two numbers", i + 2)),
            }
        }
        Ok(Self { points })
    }

    /// Reads the sidecar of `wav` if it exists: `Ok(None)` when there is none.
    pub fn load_for(wav: &Path) -> Result<Option<Self>, String> {
        let path = truth_path_for(wav);
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                Self::from_csv(&text).map(Some).map_err(|e| format!("{}: {e}", path.display()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }
}
