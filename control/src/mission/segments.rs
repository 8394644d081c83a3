//! Mission files: a list of segments (hold, step, square, sine, ramp) in TOML, each turned into a
//! target wall distance (and its rate) as a function of mission time.
//!
//! ```toml
//! name = "paper-square"
//! initial_distance_m = 0.2   # where the vehicle is held before t = 0 (default: first target)
//! [[segment]]
//! kind = "square"
//! low_m = 0.12
//! high_m = 0.2
//! half_period_s = 20.0
//! half_periods = 5
//! start = "low"
//! ```

use std::f64::consts::TAU;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::Target;

/// Largest sensible wall distance in a mission (m): the acoustic sensor's useful range ends well
/// before this (paper: beam works to about 0.5-0.7 m).
const MAX_MISSION_DISTANCE_M: f64 = 5.0;
/// Longest mission, all segments together (s): an hour, far beyond a battery, and what bounds the
/// log (72 000 rows at the 20 Hz control rate) and the metrics' work.
pub const MAX_MISSION_S: f64 = 3600.0;
/// Shortest segment or square level (s): one control tick at 20 Hz.
pub const MIN_SEGMENT_S: f64 = 0.05;
/// Most segments in a mission.
pub const MAX_SEGMENTS: usize = 1000;
/// Most square-wave levels in a mission (each is a step window for the metrics).
pub const MAX_LEVELS: u64 = 10_000;
/// Longest mission name (characters).
const MAX_NAME_CHARS: usize = 200;

/// Which level a square wave starts at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SquareStart {
    #[default]
    Low,
    High,
}

/// One piece of a mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Segment {
    /// Hold a distance for a time.
    Hold { distance_m: f64, duration_s: f64 },
    /// Jump to a distance and hold it (a hold whose start is a step in the metrics).
    Step { distance_m: f64, duration_s: f64 },
    /// Alternate between two distances, `half_periods` levels of `half_period_s` each.
    Square {
        low_m: f64,
        high_m: f64,
        half_period_s: f64,
        half_periods: u32,
        #[serde(default)]
        start: SquareStart,
    },
    /// centre + amplitude * sin(2 pi t / period), for `cycles` periods (fractions allowed).
    Sine { centre_m: f64, amplitude_m: f64, period_s: f64, cycles: f64 },
    /// Linear from one distance to another.
    Ramp { from_m: f64, to_m: f64, duration_s: f64 },
}

/// A bad mission file.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("cannot read mission {path}")]
    Read { path: String, source: std::io::Error },
    #[error("mission {path}: {message}")]
    Parse { path: String, message: String },
    #[error("mission {name:?}, segment {index}: {message}")]
    Invalid { name: String, index: usize, message: String },
    #[error("mission {name:?} has no segments")]
    Empty { name: String },
    #[error("mission {name:?}: {message}")]
    TooLarge { name: String, message: String },
}

/// A mission: named segments run back to back from t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    pub name: String,
    /// Target before t = 0 (while engaging) and where simulated vehicles start (m).
    #[serde(default)]
    pub initial_distance_m: Option<f64>,
    #[serde(rename = "segment", default)]
    pub segments: Vec<Segment>,
}

/// A stretch of constant target that starts with a change of level: what square-wave metrics use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepWindow {
    pub start_s: f64,
    pub end_s: f64,
    pub from_m: f64,
    pub to_m: f64,
}

/// Two target changes closer than this are the same level (m).
const LEVEL_EPSILON_M: f64 = 1e-4;

impl StepWindow {
    /// The window of a level `to_m` held for `duration_s` from `start_s`, if it differs from the
    /// level `from` before it (none before the first level).
    fn change(from: Option<f64>, to_m: f64, start_s: f64, duration_s: f64) -> Option<StepWindow> {
        let from_m = from?;
        ((to_m - from_m).abs() > LEVEL_EPSILON_M).then_some(StepWindow {
            start_s,
            end_s: start_s + duration_s,
            from_m,
            to_m,
        })
    }
}

impl Segment {
    pub fn duration_s(&self) -> f64 {
        match *self {
            Segment::Hold { duration_s, .. } | Segment::Step { duration_s, .. } => duration_s,
            Segment::Ramp { duration_s, .. } => duration_s,
            Segment::Square { half_period_s, half_periods, .. } => {
                half_period_s * f64::from(half_periods)
            }
            Segment::Sine { period_s, cycles, .. } => period_s * cycles,
        }
    }

    /// Target at `t_s` seconds into this segment.
    pub fn target_at(&self, t_s: f64) -> Target {
        match *self {
            Segment::Hold { distance_m, .. } | Segment::Step { distance_m, .. } => {
                Target::hold_at(distance_m)
            }
            Segment::Square { low_m, high_m, half_period_s, start, .. } => {
                let level = (t_s / half_period_s).floor() as i64;
                let low_first = start == SquareStart::Low;
                let low = (level % 2 == 0) == low_first;
                Target::hold_at(if low { low_m } else { high_m })
            }
            Segment::Sine { centre_m, amplitude_m, period_s, .. } => {
                let w = TAU / period_s;
                Target {
                    distance_m: centre_m + amplitude_m * (w * t_s).sin(),
                    rate_m_s: amplitude_m * w * (w * t_s).cos(),
                }
            }
            Segment::Ramp { from_m, to_m, duration_s } => {
                let f = (t_s / duration_s).clamp(0.0, 1.0);
                Target {
                    distance_m: from_m + (to_m - from_m) * f,
                    rate_m_s: (to_m - from_m) / duration_s,
                }
            }
        }
    }

    fn distances(&self) -> Vec<f64> {
        match *self {
            Segment::Hold { distance_m, .. } | Segment::Step { distance_m, .. } => vec![distance_m],
            Segment::Square { low_m, high_m, .. } => vec![low_m, high_m],
            Segment::Sine { centre_m, amplitude_m, .. } => {
                vec![centre_m - amplitude_m.abs(), centre_m + amplitude_m.abs()]
            }
            Segment::Ramp { from_m, to_m, .. } => vec![from_m, to_m],
        }
    }

    fn check(&self) -> Result<(), String> {
        let positive = |what: &str, x: f64, min: f64| {
            if x.is_finite() && x >= min && x <= MAX_MISSION_S {
                Ok(())
            } else {
                Err(format!("{what} {x} s must be in [{min}, {MAX_MISSION_S}]"))
            }
        };
        match *self {
            Segment::Hold { duration_s, .. }
            | Segment::Step { duration_s, .. }
            | Segment::Ramp { duration_s, .. } => {
                positive("duration_s", duration_s, MIN_SEGMENT_S)?
            }
            Segment::Square { half_period_s, half_periods, .. } => {
                positive("half_period_s", half_period_s, MIN_SEGMENT_S)?;
                if half_periods == 0 || u64::from(half_periods) > MAX_LEVELS {
                    return Err(format!("half_periods {half_periods} must be in 1..={MAX_LEVELS}"));
                }
            }
            Segment::Sine { period_s, cycles, .. } => {
                positive("period_s", period_s, 2.0 * MIN_SEGMENT_S)?;
                if !(cycles.is_finite() && cycles > 0.0) {
                    return Err(format!("cycles {cycles} must be > 0"));
                }
            }
        }
        let d = self.duration_s();
        if !(d.is_finite() && d > 0.0 && d <= MAX_MISSION_S) {
            return Err(format!("duration {d} s must be in (0, {MAX_MISSION_S}]"));
        }
        for x in self.distances() {
            if !(x.is_finite() && x > 0.0 && x <= MAX_MISSION_DISTANCE_M) {
                return Err(format!("distance {x} m must be in (0, {MAX_MISSION_DISTANCE_M}]"));
            }
        }
        Ok(())
    }
}

impl Mission {
    /// Reads and checks a mission file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, MissionError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| MissionError::Read { path: path.display().to_string(), source })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks mission TOML; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, MissionError> {
        let mission: Mission = toml::from_str(text).map_err(|e| {
            // toml's message can span lines (it lists what it expected): keep the first.
            let first = e.message().lines().next().unwrap_or("invalid TOML");
            let message = match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}: {first}")
                }
                None => first.to_string(),
            };
            MissionError::Parse { path: origin.to_string(), message }
        })?;
        mission.validate()?;
        Ok(mission)
    }

    /// Checks every segment.
    pub fn validate(&self) -> Result<(), MissionError> {
        if self.segments.is_empty() {
            return Err(MissionError::Empty { name: self.name.clone() });
        }
        let whole = |message: String| MissionError::TooLarge {
            name: self.name.chars().take(MAX_NAME_CHARS).collect(),
            message,
        };
        if self.name.chars().count() > MAX_NAME_CHARS {
            return Err(whole(format!("name longer than {MAX_NAME_CHARS} characters")));
        }
        if self.segments.len() > MAX_SEGMENTS {
            return Err(whole(format!("{} segments, at most {MAX_SEGMENTS}", self.segments.len())));
        }
        for (index, s) in self.segments.iter().enumerate() {
            s.check().map_err(|message| MissionError::Invalid {
                name: self.name.clone(),
                index,
                message,
            })?;
        }
        if let Some(d) = self.initial_distance_m {
            if !(d.is_finite() && d > 0.0 && d <= MAX_MISSION_DISTANCE_M) {
                return Err(whole(format!(
                    "initial_distance_m {d} must be in (0, {MAX_MISSION_DISTANCE_M}] m"
                )));
            }
        }
        let total_s = self.duration_s();
        // NaN fails the range check too
        if !(0.0..=MAX_MISSION_S).contains(&total_s) {
            return Err(whole(format!("total duration {total_s} s is over {MAX_MISSION_S} s")));
        }
        let levels: u64 = self
            .segments
            .iter()
            .map(|s| match s {
                Segment::Square { half_periods, .. } => u64::from(*half_periods),
                _ => 1,
            })
            .sum();
        if levels > MAX_LEVELS {
            return Err(whole(format!("{levels} levels in all, at most {MAX_LEVELS}")));
        }
        Ok(())
    }

    /// Total duration (s).
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(Segment::duration_s).sum()
    }

    /// Where the mission starts (m): `initial_distance_m`, else the first target.
    pub fn initial_distance_m(&self) -> f64 {
        self.initial_distance_m.unwrap_or_else(|| self.target_at(0.0).distance_m)
    }

    /// Target at mission time `t_s` (the last target after the end, the first before 0).
    pub fn target_at(&self, t_s: f64) -> Target {
        if t_s < 0.0 {
            if let Some(d) = self.initial_distance_m {
                return Target::hold_at(d);
            }
        }
        let mut start = 0.0;
        for s in &self.segments {
            let d = s.duration_s();
            if t_s < start + d {
                return s.target_at((t_s - start).max(0.0));
            }
            start += d;
        }
        match self.segments.last() {
            Some(s) => Target { rate_m_s: 0.0, ..s.target_at(s.duration_s()) },
            None => Target::hold_at(0.0),
        }
    }

    /// Every stretch of constant target that begins with a level change (square waves, steps, and
    /// holds that differ from what came before), with the level before and after.
    pub fn step_windows(&self) -> Vec<StepWindow> {
        let mut out = Vec::new();
        let mut previous = self.initial_distance_m;
        let mut start = 0.0;
        for s in &self.segments {
            match *s {
                Segment::Square { half_period_s, half_periods, .. } => {
                    for k in 0..half_periods {
                        let t0 = start + f64::from(k) * half_period_s;
                        let level = s.target_at(f64::from(k) * half_period_s).distance_m;
                        out.extend(StepWindow::change(previous, level, t0, half_period_s));
                        previous = Some(level);
                    }
                }
                Segment::Hold { distance_m, duration_s }
                | Segment::Step { distance_m, duration_s } => {
                    out.extend(StepWindow::change(previous, distance_m, start, duration_s));
                    previous = Some(distance_m);
                }
                Segment::Sine { .. } | Segment::Ramp { .. } => {
                    previous = Some(s.target_at(s.duration_s()).distance_m);
                }
            }
            start += s.duration_s();
        }
        out
    }

    /// Time windows of the sine segments, `(start_s, end_s)`.
    pub fn sine_windows(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut start = 0.0;
        for s in &self.segments {
            if matches!(s, Segment::Sine { .. }) {
                out.push((start, start + s.duration_s()));
            }
            start += s.duration_s();
        }
        out
    }

    /// The paper's square test: 120 and 200 mm, 20 s each, 2.5 periods (100 s), from 200 mm.
    pub fn paper_square() -> Self {
        Mission {
            name: "paper-square".into(),
            initial_distance_m: Some(0.2),
            segments: vec![Segment::Square {
                low_m: 0.12,
                high_m: 0.2,
                half_period_s: 20.0,
                half_periods: 5,
                start: SquareStart::Low,
            }],
        }
    }

    /// The paper's sine test: 175 mm +- 35 mm, 20 s period, 4 periods (80 s), from 175 mm.
    pub fn paper_sine() -> Self {
        Mission {
            name: "paper-sine".into(),
            initial_distance_m: Some(0.175),
            segments: vec![Segment::Sine {
                centre_m: 0.175,
                amplitude_m: 0.035,
                period_s: 20.0,
                cycles: 4.0,
            }],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_square_levels_and_steps() {
        let m = Mission::paper_square();
        assert_eq!(m.duration_s(), 100.0);
        assert_eq!(m.target_at(-1.0).distance_m, 0.2);
        assert_eq!(m.target_at(5.0).distance_m, 0.12);
        assert_eq!(m.target_at(25.0).distance_m, 0.2);
        assert_eq!(m.target_at(99.0).distance_m, 0.12);
        let steps = m.step_windows();
        assert_eq!(steps.len(), 5);
        assert_eq!((steps[0].from_m, steps[0].to_m), (0.2, 0.12));
        assert_eq!((steps[1].start_s, steps[1].to_m), (20.0, 0.2));
    }

    #[test]
    fn paper_sine_target_and_rate() {
        let m = Mission::paper_sine();
        assert_eq!(m.duration_s(), 80.0);
        let t = m.target_at(5.0); // quarter period: peak, zero rate
        assert!((t.distance_m - 0.21).abs() < 1e-12 && t.rate_m_s.abs() < 1e-12);
        let t = m.target_at(0.0);
        assert!((t.rate_m_s - 0.035 * TAU / 20.0).abs() < 1e-12);
        assert_eq!(m.sine_windows(), vec![(0.0, 80.0)]);
    }

    #[test]
    fn shipped_examples_match_the_builtin_paper_missions() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/missions");
        let sq = Mission::load(format!("{dir}/paper-square.toml")).expect("square example");
        assert_eq!(sq, Mission::paper_square());
        let sine = Mission::load(format!("{dir}/paper-sine.toml")).expect("sine example");
        assert_eq!(sine, Mission::paper_sine());
    }

    #[test]
    fn every_segment_kind_parses_and_bad_ones_are_named() {
        let text = r#"
name = "all"
[[segment]]
kind = "hold"
distance_m = 0.3
duration_s = 2
[[segment]]
kind = "step"
distance_m = 0.2
duration_s = 3
[[segment]]
kind = "ramp"
from_m = 0.2
to_m = 0.4
duration_s = 4
[[segment]]
kind = "sine"
centre_m = 0.3
amplitude_m = 0.05
period_s = 10
cycles = 0.5
"#;
        let m = Mission::parse(text, "all.toml").expect("parses");
        assert_eq!(m.duration_s(), 14.0);
        assert!((m.target_at(7.0).distance_m - 0.3).abs() < 1e-12); // halfway up the ramp
        assert_eq!(m.step_windows().len(), 1); // hold 0.3 -> step 0.2
        let bad = text.replace("duration_s = 3", "duration_s = -3");
        let e = Mission::parse(&bad, "bad.toml").expect_err("negative duration");
        assert!(e.to_string().contains("segment 1"), "{e}");
        let e = Mission::parse("name = \"x\"\n[[segment]]\nkind = \"loop\"\n", "x.toml")
            .expect_err("unknown kind");
        assert!(e.to_string().contains("x.toml"), "{e}");
        assert!(matches!(Mission::parse("name = \"e\"", "e"), Err(MissionError::Empty { .. })));
    }

    #[test]
    fn a_toml_syntax_error_is_one_line_naming_the_line() {
        // Found by fuzzing (fuzz/ config_loaders): toml's message for a stray character before a
        // string spans two lines.
        let e =
            Mission::parse("name = \"m\"\nkind =`\"square\"\n", "m.toml").expect_err("bad TOML");
        let text = e.to_string();
        assert!(!text.contains('\n'), "{text:?}");
        assert!(text.starts_with("mission m.toml: line 2: "), "{text}");
    }

    #[test]
    fn the_issue_s_billion_nanosecond_levels_and_other_huge_missions_are_refused() {
        let square = |half_period: &str, levels: &str| {
            format!("name = \"q\"\n[[segment]]\nkind = \"square\"\nlow_m = 0.12\nhigh_m = 0.2\nhalf_period_s = {half_period}\nhalf_periods = {levels}\n")
        };
        for (hp, n) in [("1e-9", "1000000000"), ("1e-9", "1"), ("0.5", "1000000"), ("3600", "2")] {
            let e = Mission::parse(&square(hp, n), "q.toml").expect_err("refused");
            assert!(e.to_string().contains("segment 0"), "{e}");
        }
        assert!(Mission::parse(&square("0.5", "100"), "ok").is_ok());
        // many segments that are each fine but too long together
        let mut text = String::from("name = \"long\"\n");
        for _ in 0..2 {
            text.push_str("[[segment]]\nkind = \"hold\"\ndistance_m = 0.2\nduration_s = 2000\n");
        }
        let e = Mission::parse(&text, "long").expect_err("over an hour");
        assert!(e.to_string().contains("total duration"), "{e}");
    }
}
