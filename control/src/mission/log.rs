//! One row per control tick of a mission run, and the CSV the `mission` command writes.

use std::io::Write;

/// CSV header, one column per `LogRow` field in order.
pub const CSV_HEADER: &str = "time_s,target_m,estimate_m,quality,truth_m,rangefinder_m,setpoint_forward,commanded_distance_m,mode";

/// What the runner saw and did at one control tick. Empty optionals are empty CSV cells.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRow {
    /// Mission time (s); negative while engaging.
    pub time_s: f64,
    /// Target wall distance (m).
    pub target_m: f64,
    /// Latest estimate the controller was fed (m) and its quality.
    pub estimate_m: Option<f64>,
    pub quality: Option<u8>,
    /// True wall distance, when the run knows it (simulation) (m).
    pub truth_m: Option<f64>,
    /// Optical rangefinder reading, when one reports (m).
    pub rangefinder_m: Option<f64>,
    /// The setpoint's forward component: offset (m) for position, speed (m/s) for velocity.
    pub setpoint_forward: Option<f64>,
    /// Wall distance the setpoint aims for (m).
    pub commanded_distance_m: Option<f64>,
    /// Engagement/hold state, e.g. "active", "hold:estimate-stale", "disengaged:mode-changed".
    pub mode: String,
}

impl LogRow {
    /// The distance the metrics judge: the truth when known, else the rangefinder.
    pub fn reference_m(&self) -> Option<f64> {
        self.truth_m.or(self.rangefinder_m)
    }
}

fn cell(out: &mut String, v: Option<f64>) {
    if let Some(v) = v {
        out.push_str(&format!("{v:.5}"));
    }
}

/// Writes the rows as CSV with [`CSV_HEADER`].
pub fn write_csv<W: Write>(mut w: W, rows: &[LogRow]) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    for r in rows {
        write_row(&mut w, r)?;
    }
    Ok(())
}

/// Writes one row as a CSV line (for logs written as the mission runs).
pub fn write_row<W: Write>(mut w: W, r: &LogRow) -> std::io::Result<()> {
    let mut line = format!("{:.4},{:.5},", r.time_s, r.target_m);
    cell(&mut line, r.estimate_m);
    line.push(',');
    if let Some(q) = r.quality {
        line.push_str(&q.to_string());
    }
    line.push(',');
    cell(&mut line, r.truth_m);
    line.push(',');
    cell(&mut line, r.rangefinder_m);
    line.push(',');
    cell(&mut line, r.setpoint_forward);
    line.push(',');
    cell(&mut line, r.commanded_distance_m);
    line.push(',');
    line.push_str(&r.mode);
    writeln!(w, "{line}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_the_header_and_empty_cells_for_missing_values() {
        let row = LogRow {
            time_s: 1.5,
            target_m: 0.12,
            estimate_m: Some(0.125),
            quality: Some(80),
            truth_m: None,
            rangefinder_m: Some(0.121),
            setpoint_forward: None,
            commanded_distance_m: None,
            mode: "hold:estimate-stale".into(),
        };
        let mut out = Vec::new();
        write_csv(&mut out, &[row]).expect("write to memory");
        let text = String::from_utf8(out).expect("utf8");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(CSV_HEADER));
        assert_eq!(lines.next(), Some("1.5000,0.12000,0.12500,80,,0.12100,,,hold:estimate-stale"));
        assert_eq!(CSV_HEADER.split(',').count(), 9);
    }
}
