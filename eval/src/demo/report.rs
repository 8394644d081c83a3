//! The demo's outputs: metrics.json (the schema: means over the three runs), details.json
//! (every run), and report.md with the paper's two tables beside ours, the paper-law comparison,
//! the fault-injection run and the targets.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use super::matrix::{law_name, DemoFeedback, DemoOutcome, DemoTest};
use propsonar_control::mission::{RunnerState, SineMetrics, SquareMetrics};
use propsonar_control::{ControlEvent, ControlLaw, ControllerConfig, HoldReason, RejectReason};

/// The paper's Table II (closed-loop square test): ss error, ss std (mm), rise (s), overshoot (%).
pub const PAPER_SQUARE: [(&str, f64, f64, f64, Option<f64>); 3] = [
    ("rangefinder", 2.8, 2.3, 3.77, None),
    ("beam", 19.7, 34.4, 4.59, Some(43.06)),
    ("channel", 34.9, 40.3, 6.11, Some(32.39)),
];
/// The paper's Table III (closed-loop sine test): avg, std, max error (mm).
pub const PAPER_SINE: [(&str, f64, f64, f64); 3] =
    [("rangefinder", 8.4, 4.0, 22.0), ("beam", 7.7, 5.0, 25.1), ("channel", 13.1, 10.3, 51.7)];

/// Square metrics in metrics.json.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SquareRow {
    pub ss_error_mm: f64,
    pub ss_std_mm: f64,
    pub rise_time_s: f64,
    pub overshoot_pct: f64,
}

/// Sine metrics in metrics.json.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SineRow {
    pub avg_error_mm: f64,
    pub std_mm: f64,
    pub max_error_mm: f64,
}

/// metrics.json exactly as the issue specifies.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MetricsJson {
    pub square: BTreeMap<String, SquareRow>,
    pub sine: BTreeMap<String, SineRow>,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn runs(
    outcomes: &[DemoOutcome],
    test: DemoTest,
    feedback: DemoFeedback,
    law: ControlLaw,
) -> Vec<&propsonar_sitl::world::WorldResult> {
    outcomes
        .iter()
        .filter(|o| o.job.test == test && o.job.feedback == feedback && o.job.law == law)
        .filter_map(|o| o.result.as_ref().ok())
        .collect()
}

fn square_of(rs: &[&propsonar_sitl::world::WorldResult]) -> Option<SquareRow> {
    let m: Vec<SquareMetrics> = rs.iter().filter_map(|r| r.metrics.square).collect();
    (!m.is_empty()).then(|| SquareRow {
        ss_error_mm: mean(m.iter().map(|x| x.ss_error_mm)),
        ss_std_mm: mean(m.iter().map(|x| x.ss_std_mm)),
        rise_time_s: mean(m.iter().map(|x| x.rise_time_s)),
        overshoot_pct: mean(m.iter().map(|x| x.overshoot_pct)),
    })
}

fn sine_of(rs: &[&propsonar_sitl::world::WorldResult]) -> Option<SineRow> {
    let m: Vec<SineMetrics> = rs.iter().filter_map(|r| r.metrics.sine).collect();
    (!m.is_empty()).then(|| SineRow {
        avg_error_mm: mean(m.iter().map(|x| x.avg_error_mm)),
        std_mm: mean(m.iter().map(|x| x.std_mm)),
        max_error_mm: mean(m.iter().map(|x| x.max_error_mm)),
    })
}

/// Means over the three default-law runs per cell.
pub fn metrics_json(outcomes: &[DemoOutcome]) -> MetricsJson {
    let mut square = BTreeMap::new();
    let mut sine = BTreeMap::new();
    for f in DemoFeedback::ALL {
        if let Some(row) = square_of(&runs(outcomes, DemoTest::Square, f, ControlLaw::Tracking)) {
            square.insert(f.name().to_string(), row);
        }
        if let Some(row) = sine_of(&runs(outcomes, DemoTest::Sine, f, ControlLaw::Tracking)) {
            sine.insert(f.name().to_string(), row);
        }
    }
    MetricsJson { square, sine }
}

/// Estimate error vs truth over a run's mission (what the controller was fed), mm.
fn estimate_errors(r: &propsonar_sitl::world::WorldResult) -> (f64, f64, f64, usize) {
    let e: Vec<f64> = r
        .log
        .iter()
        .filter(|x| x.time_s >= 0.0)
        .filter_map(|x| Some((x.estimate_m? - x.truth_m?) * 1e3))
        .collect();
    let n = e.len().max(1) as f64;
    let bias = e.iter().sum::<f64>() / n;
    let mae = e.iter().map(|x| x.abs()).sum::<f64>() / n;
    let max = e.iter().map(|x| x.abs()).fold(0.0, f64::max);
    (bias, mae, max, e.iter().filter(|x| x.abs() > 30.0).count())
}

/// Per-run record for details.json.
#[derive(Debug, Serialize)]
pub struct RunRecord {
    pub label: String,
    pub test: &'static str,
    pub feedback: &'static str,
    pub law: &'static str,
    pub flavour: String,
    pub seed: u64,
    pub state: String,
    pub square: Option<SquareMetrics>,
    pub sine: Option<SineMetrics>,
    pub min_true_distance_m: Option<f64>,
    pub min_commanded_distance_m: Option<f64>,
    pub estimate_bias_mm: f64,
    pub estimate_mean_abs_error_mm: f64,
    pub estimate_max_abs_error_mm: f64,
    pub wall_clock_s: f64,
    pub error: Option<String>,
}

pub fn run_records(outcomes: &[DemoOutcome]) -> Vec<RunRecord> {
    outcomes
        .iter()
        .map(|o| {
            let j = o.job;
            let (state, square, sine, min_t, min_c, est, err) = match &o.result {
                Ok(r) => (
                    format!("{:?}", r.runner_state),
                    r.metrics.square,
                    r.metrics.sine,
                    Some(r.min_true_distance_m),
                    r.metrics.min_commanded_distance_m,
                    estimate_errors(r),
                    None,
                ),
                Err(e) => (
                    "error".into(),
                    None,
                    None,
                    None,
                    None,
                    (f64::NAN, f64::NAN, f64::NAN, 0),
                    Some(e.clone()),
                ),
            };
            RunRecord {
                label: j.label(),
                test: j.test.name(),
                feedback: j.feedback.name(),
                law: law_name(j.law),
                flavour: j.flavour.to_string(),
                seed: j.seed,
                state,
                square,
                sine,
                min_true_distance_m: min_t,
                min_commanded_distance_m: min_c,
                estimate_bias_mm: est.0,
                estimate_mean_abs_error_mm: est.1,
                estimate_max_abs_error_mm: est.2,
                wall_clock_s: o.wall_clock_s,
                error: err,
            }
        })
        .collect()
}

fn f1(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.1}")
    } else {
        "-".into()
    }
}

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "-".into()
    }
}

fn check(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "**not met**"
    }
}

/// One row per demo feedback: the paper's numbers of its method (beam-paper and channel-paper,
/// the paper's own pipeline, are shown against the paper's beam and channel rows too).
fn paper_rows<R: Copy>(
    table: &[R],
    name: impl Fn(&R) -> &'static str,
    rename: impl Fn(&R, &'static str) -> R,
) -> Vec<R> {
    DemoFeedback::ALL
        .iter()
        .filter_map(|f| {
            let base = f.name().trim_end_matches("-paper");
            table.iter().find(|r| name(r) == base).map(|r| rename(r, f.name()))
        })
        .collect()
}

/// `f` of the value, or "-" when there is none (a cell of a run that failed or was not flown).
fn cell<T>(x: Option<T>, f: impl Fn(T) -> String) -> String {
    x.map_or_else(|| "-".into(), f)
}

/// report.md: the introduction, one section per table, the targets and the list of files.
pub fn report_markdown(outcomes: &[DemoOutcome], elapsed_s: f64, threads: usize) -> String {
    let m = metrics_json(outcomes);
    let mut s = String::new();
    write_intro(&mut s, outcomes.len(), elapsed_s, threads);
    write_square_table(&mut s, &m);
    write_sine_table(&mut s, &m);
    write_law_table(&mut s, outcomes);
    write_estimate_table(&mut s, outcomes);
    write_fault_table(&mut s, outcomes);
    write_targets(&mut s, outcomes, &m);
    let _ = writeln!(s, "\n## Files\n\n- metrics.json: the tables above (means over the three runs)\n- details.json: every run\n- square.png, sine.png: position vs commanded, per feedback (seed 1)\n- estimates-square.png, estimates-sine.png: estimates vs truth (seed 1)\n- heatmap-square-beam.png, heatmap-square-channel.png, heatmap-sine-beam.png, heatmap-sine-channel.png: delay series over time (seed 1)\n");
    s
}

/// The title and the paragraph saying what was flown.
fn write_intro(s: &mut String, runs: usize, elapsed_s: f64, threads: usize) {
    let _ = writeln!(s, "# propsonar demo: closed-loop wall hold in SITL\n");
    let _ = writeln!(
        s,
        "The paper's closed-loop tests (Sharma et al., Sec. III-E) flown against the mock autopilot on a \
virtual clock: square (120/200 mm, 20 s levels, 100 s) and sine (175 +- 35 mm, 20 s period, 80 s), \
each with rangefinder, beam and channel feedback (tracked extraction, the dsp default) and beam-paper and \
channel-paper (the same methods with the paper's extraction rule: top-3 bins, d = t c / 2, as the paper ran them), three seeded runs (seeds 1, 2, 3; seed 2 on the PX4-like \
autopilot, 1 and 3 on the ArduPilot-like one). Metrics are judged on the simulated true distance; \
numbers are means over the three runs (metrics.json). Controller: the default `tracking` law. \
{runs} runs in {elapsed_s:.0} s wall clock on {threads} threads.\n"
    );
}

/// Our square-wave means beside the paper's Table II.
fn write_square_table(s: &mut String, m: &MetricsJson) {
    let _ = writeln!(s, "## Square wave (paper Table II)\n");
    let _ = writeln!(s, "| Method | SS error v. target | SS std. dev. | Rise time | Overshoot % | paper: SS error | SS std | rise | overshoot |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for (name, pe, ps, pr, po) in paper_rows(&PAPER_SQUARE, |r| r.0, |r, n| (n, r.1, r.2, r.3, r.4))
    {
        let ours = m.square.get(name);
        let _ = writeln!(
            s,
            "| {name} | {} mm | {} mm | {} s | {} % | {pe} mm | {ps} mm | {pr} s | {} |",
            cell(ours, |r| f1(r.ss_error_mm)),
            cell(ours, |r| f1(r.ss_std_mm)),
            cell(ours, |r| f2(r.rise_time_s)),
            cell(ours, |r| f1(r.overshoot_pct)),
            po.map_or("n/a".into(), |p| format!("{p} %")),
        );
    }
}

/// Our sine-wave means beside the paper's Table III.
fn write_sine_table(s: &mut String, m: &MetricsJson) {
    let _ = writeln!(s, "\n## Sine wave (paper Table III)\n");
    let _ = writeln!(s, "| Method | Avg error v. target | Std. dev. | Max error v. target | paper: avg | std | max |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (name, pa, ps, pm) in paper_rows(&PAPER_SINE, |r| r.0, |r, n| (n, r.1, r.2, r.3)) {
        let ours = m.sine.get(name);
        let _ = writeln!(
            s,
            "| {name} | {} mm | {} mm | {} mm | {pa} mm | {ps} mm | {pm} mm |",
            cell(ours, |r| f1(r.avg_error_mm)),
            cell(ours, |r| f1(r.std_mm)),
            cell(ours, |r| f1(r.max_error_mm)),
        );
    }
}

/// The first seed's run of `test` with feedback `f` and control law `law`, if it succeeded.
fn seed1_run(
    outcomes: &[DemoOutcome],
    test: DemoTest,
    f: DemoFeedback,
    law: ControlLaw,
) -> Option<&propsonar_sitl::world::WorldResult> {
    outcomes
        .iter()
        .find(|o| o.job.test == test && o.job.feedback == f && o.job.law == law && o.job.seed == 1)
        .and_then(|o| o.result.as_ref().ok())
}

/// The default (tracking) law against the paper's law on the first seed.
fn write_law_table(s: &mut String, outcomes: &[DemoOutcome]) {
    let _ =
        writeln!(s, "\n## Default (tracking) law vs the paper's law (seed 1, ArduPilot-like)\n");
    let _ = writeln!(s, "The paper's law: x_c = Kp (x_t - x_p) per estimate, Kp = {}. Same vehicle, sensor and seed.\n", ControllerConfig::default().paper_kp);
    let _ = writeln!(s, "| Feedback | Law | SS error | SS std | Rise | Overshoot | Sine avg | Sine std | Sine max |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for f in DemoFeedback::PAPER_TABLE {
        for law in [ControlLaw::Paper, ControlLaw::Tracking] {
            let sq = seed1_run(outcomes, DemoTest::Square, f, law).and_then(|r| r.metrics.square);
            let si = seed1_run(outcomes, DemoTest::Sine, f, law).and_then(|r| r.metrics.sine);
            let _ = writeln!(
                s,
                "| {} | {} | {} mm | {} mm | {} s | {} % | {} mm | {} mm | {} mm |",
                f.name(),
                law_name(law),
                cell(sq, |x| f1(x.ss_error_mm)),
                cell(sq, |x| f1(x.ss_std_mm)),
                cell(sq, |x| f2(x.rise_time_s)),
                cell(sq, |x| f1(x.overshoot_pct)),
                cell(si, |x| f1(x.avg_error_mm)),
                cell(si, |x| f1(x.std_mm)),
                cell(si, |x| f1(x.max_error_mm)),
            );
        }
    }
}

/// What the controller was fed against the truth, per test and feedback.
fn write_estimate_table(s: &mut String, outcomes: &[DemoOutcome]) {
    let _ = writeln!(
        s,
        "\n## Estimates vs truth (what the controller was fed; default law, all seeds)\n"
    );
    let _ = writeln!(
        s,
        "| Test | Feedback | bias | mean abs error | max abs error | estimates off by > 30 mm |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for test in [DemoTest::Square, DemoTest::Sine] {
        for f in DemoFeedback::ALL {
            let rs = runs(outcomes, test, f, ControlLaw::Tracking);
            let e: Vec<_> = rs.iter().map(|r| estimate_errors(r)).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} mm | {} mm | {} mm | {} |",
                test.name(),
                f.name(),
                f1(mean(e.iter().map(|x| x.0))),
                f1(mean(e.iter().map(|x| x.1))),
                f1(e.iter().map(|x| x.2).fold(0.0, f64::max)),
                e.iter().map(|x| x.3).sum::<usize>()
            );
        }
    }
}

/// The fault-injection runs: end state, closest approach and what the safety layer did.
fn write_fault_table(s: &mut String, outcomes: &[DemoOutcome]) {
    let _ = writeln!(s, "\n## Fault injection (beam, tracking law, 60 s square)\n");
    let _ = writeln!(s, "Sensor stalls for 2 s at t = 20 s, 5 % of estimates replaced by confident wrong ones (0.05-1 m), the companion-autopilot link drops for 0.8 s at t = 45 s.\n");
    let _ = writeln!(s, "| Autopilot | End state | min true distance | min commanded distance | stale holds | position holds | outliers rejected | min-distance clamps |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for o in outcomes.iter().filter(|o| o.job.test == DemoTest::Faults) {
        if let Ok(r) = &o.result {
            let _ = writeln!(
                s,
                "| {} | {:?} | {:.1} mm | {} | {} | {} | {} | {} |",
                o.job.flavour,
                r.runner_state,
                r.min_true_distance_m * 1e3,
                cell(r.metrics.min_commanded_distance_m, |d| format!("{:.1} mm", d * 1e3)),
                r.count_events(|e| *e == ControlEvent::HoldEntered(HoldReason::EstimateStale)),
                r.count_events(|e| *e == ControlEvent::HoldEntered(HoldReason::PositionStale)),
                r.count_events(|e| matches!(
                    e,
                    ControlEvent::EstimateRejected(RejectReason::Outlier { .. })
                )),
                r.count_events(|e| matches!(e, ControlEvent::MinDistanceClamped { .. })),
            );
        }
    }
}

/// The issue-7 targets: the accuracy limits, beam against channel, and the safety rows.
fn write_targets(s: &mut String, outcomes: &[DemoOutcome], m: &MetricsJson) {
    let _ = writeln!(s, "\n## Targets (issue 7, SITL)\n");
    let _ = writeln!(s, "| Target | Measured | |\n|---|---|---|");
    write_limit_rows(s, m);
    write_beam_vs_channel_rows(s, m);
    write_safety_rows(s, outcomes);
}

/// Beam's square and sine means against their limits (measured <= limit meets it).
fn write_limit_rows(s: &mut String, m: &MetricsJson) {
    // (target, measured, limit, unit, format)
    type Row = (&'static str, f64, f64, &'static str, fn(f64) -> String);
    let mut rows: Vec<Row> = Vec::new();
    if let Some(b) = m.square.get("beam") {
        rows.extend([
            ("beam square SS error <= 10 mm", b.ss_error_mm, 10.0, "mm", f1 as fn(f64) -> String),
            ("beam square overshoot <= 20 %", b.overshoot_pct, 20.0, "%", f1),
            ("beam square rise time <= 4.6 s", b.rise_time_s, 4.6, "s", f2),
        ]);
    }
    if let Some(b) = m.sine.get("beam") {
        rows.extend([
            ("beam sine avg error <= 7.7 mm", b.avg_error_mm, 7.7, "mm", f1 as fn(f64) -> String),
            ("beam sine max error <= 25 mm", b.max_error_mm, 25.0, "mm", f1),
        ]);
    }
    for (target, value, limit, unit, format) in rows {
        let _ = writeln!(s, "| {target} | {} {unit} | {} |", format(value), check(value <= limit));
    }
}

/// Beam better than channel in both tests, with each extraction rule.
fn write_beam_vs_channel_rows(s: &mut String, m: &MetricsJson) {
    for (label, beam, channel) in [
        ("tracked extraction (dsp default)", "beam", "channel"),
        ("the paper's extraction rule", "beam-paper", "channel-paper"),
    ] {
        let (Some(b), Some(c), Some(bs), Some(cs)) =
            (m.square.get(beam), m.square.get(channel), m.sine.get(beam), m.sine.get(channel))
        else {
            continue;
        };
        let better = b.ss_error_mm < c.ss_error_mm && bs.avg_error_mm < cs.avg_error_mm;
        let _ = writeln!(
            s,
            "| beam better than channel, {label} (square SS error and sine avg error) | {} vs {} mm, {} vs {} mm | {} |",
            f1(b.ss_error_mm), f1(c.ss_error_mm), f1(bs.avg_error_mm), f1(cs.avg_error_mm), check(better)
        );
    }
}

/// Never inside the minimum distance, and every run finished, over every run incl. faults.
fn write_safety_rows(s: &mut String, outcomes: &[DemoOutcome]) {
    let min_distance = ControllerConfig::default().min_distance_m;
    let all_ok: Vec<_> = outcomes.iter().filter_map(|o| o.result.as_ref().ok()).collect();
    let min_true = all_ok.iter().map(|r| r.min_true_distance_m).fold(f64::INFINITY, f64::min);
    let min_cmd = all_ok
        .iter()
        .filter_map(|r| r.metrics.min_commanded_distance_m)
        .fold(f64::INFINITY, f64::min);
    let finished = all_ok.iter().filter(|r| r.runner_state == RunnerState::Finished).count();
    let _ = writeln!(
        s,
        "| never commanded inside the {:.0} mm minimum, any run incl. faults | min commanded {:.1} mm, min true {:.1} mm | {} |",
        min_distance * 1e3,
        min_cmd * 1e3,
        min_true * 1e3,
        check(min_cmd >= min_distance - 1e-6 && min_true >= min_distance)
    );
    let _ = writeln!(
        s,
        "| every run finished its mission | {finished} of {} | {} |",
        outcomes.len(),
        check(finished == outcomes.len())
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::matrix::demo_jobs;
    use propsonar_control::mission::LogRow;
    use propsonar_control::TimedEvent;
    use propsonar_sitl::world::WorldResult;

    /// A log of `n` rows at 10 Hz whose estimate is off the truth by `error_mm`.
    fn log(n: usize, error_mm: f64) -> Vec<LogRow> {
        (0..n)
            .map(|i| LogRow {
                time_s: i as f64 * 0.1 - 1.0,
                target_m: 0.2,
                estimate_m: Some(0.2 + error_mm * 1e-3),
                quality: Some(90),
                truth_m: Some(0.2),
                rangefinder_m: None,
                setpoint_forward: Some(0.0),
                commanded_distance_m: Some(0.2),
                mode: "active".into(),
            })
            .collect()
    }

    /// Every job of the real matrix with made-up, job-dependent metrics; one run failed and one
    /// aborted, so the failure paths of the report show too.
    fn synthetic_outcomes() -> Vec<DemoOutcome> {
        demo_jobs()
            .into_iter()
            .enumerate()
            .map(|(i, job)| {
                let k = i as f64;
                let result = if job.test == DemoTest::Sine
                    && job.feedback == DemoFeedback::ChannelPaper
                    && job.seed == 3
                {
                    Err("world: synthetic failure".to_string())
                } else {
                    let square = (job.test != DemoTest::Sine).then_some(SquareMetrics {
                        ss_error_mm: 3.0 + k,
                        ss_std_mm: 1.5 + 0.5 * k,
                        rise_time_s: 3.0 + 0.01 * k,
                        overshoot_pct: 2.0 * k,
                        steps: 4,
                        steps_not_risen: 0,
                    });
                    let sine = (job.test == DemoTest::Sine).then_some(SineMetrics {
                        avg_error_mm: 4.0 + 0.3 * k,
                        std_mm: 2.0 + 0.1 * k,
                        max_error_mm: 20.0 + k,
                    });
                    let events = if job.test == DemoTest::Faults {
                        vec![
                            ControlEvent::HoldEntered(HoldReason::EstimateStale),
                            ControlEvent::HoldEntered(HoldReason::PositionStale),
                            ControlEvent::EstimateRejected(RejectReason::Outlier {
                                innovation_m: 0.4,
                            }),
                            ControlEvent::EstimateRejected(RejectReason::Outlier {
                                innovation_m: 0.5,
                            }),
                        ]
                    } else {
                        vec![ControlEvent::Started]
                    };
                    Ok(WorldResult {
                        log: log(20 + i, k - 10.0),
                        metrics: propsonar_control::mission::MissionMetrics {
                            square,
                            sine,
                            min_distance_m: Some(0.12),
                            min_commanded_distance_m: Some(0.1 + 0.001 * k),
                        },
                        runner_state: if i == 4 {
                            RunnerState::Engaging
                        } else {
                            RunnerState::Finished
                        },
                        events: events
                            .into_iter()
                            .map(|event| TimedEvent {
                                at: propsonar_control::Instant::from_millis(1_000),
                                event,
                            })
                            .collect(),
                        counters: Default::default(),
                        min_true_distance_m: 0.09 + 0.001 * k,
                        mode_changes: Vec::new(),
                        wire_errors: 0,
                        delay_series: Vec::new(),
                        simulated_s: 100.0,
                        setpoints_sent: 10,
                        min_commanded_true_distance_m: 0.1 + 0.001 * k,
                        plausibility_peak: (0.0, 0.0),
                        implausible: None,
                        foreign: Default::default(),
                        release: propsonar_autopilot::session::ReleaseStatus::NotRequested,
                        release_latency_s: None,
                    })
                };
                DemoOutcome { job, result, wall_clock_s: 1.0 + k }
            })
            .collect()
    }

    /// report.md of the synthetic matrix, captured before report_markdown was split into one
    /// function per table: the text must not change unless a change of the report is intended.
    const SYNTHETIC_REPORT: &str = include_str!("../../testdata/demo-report-synthetic.md");

    #[test]
    fn report_is_byte_identical_to_the_captured_one() {
        let md = report_markdown(&synthetic_outcomes(), 123.4, 2);
        assert_eq!(md, SYNTHETIC_REPORT);
    }

    #[test]
    fn report_has_every_table_with_one_row_per_cell() {
        let md = report_markdown(&synthetic_outcomes(), 123.4, 2);
        let section = |title: &str| {
            let start = md.find(title).unwrap_or_else(|| panic!("no {title}"));
            let body = &md[start + title.len()..];
            let end = body.find("\n## ").unwrap_or(body.len());
            body[..end].lines().filter(|l| l.starts_with("| ") && !l.starts_with("|---")).count()
        };
        // header row + one row per feedback / (feedback, law) / (test, feedback) / flavour
        assert_eq!(section("## Square wave"), 1 + DemoFeedback::ALL.len());
        assert_eq!(section("## Sine wave"), 1 + DemoFeedback::ALL.len());
        assert_eq!(section("## Default (tracking) law"), 1 + 2 * DemoFeedback::PAPER_TABLE.len());
        assert_eq!(section("## Estimates vs truth"), 1 + 2 * DemoFeedback::ALL.len());
        assert_eq!(section("## Fault injection"), 1 + 2);
        assert_eq!(section("## Targets"), 1 + 5 + 2 + 2);
        // one failed and one unfinished run of 38
        assert!(md.contains("| every run finished its mission | 36 of 38 | **not met** |"), "{md}");
    }

    #[test]
    fn a_cell_without_runs_is_a_dash() {
        let outcomes: Vec<DemoOutcome> = synthetic_outcomes()
            .into_iter()
            .filter(|o| !(o.job.test == DemoTest::Sine && o.job.feedback == DemoFeedback::Beam))
            .collect();
        let md = report_markdown(&outcomes, 1.0, 1);
        assert!(md.contains("| beam | - mm | - mm | - mm | 7.7 mm | 5 mm | 25.1 mm |"), "{md}");
        // no beam sine means: the sine targets and the beam-vs-channel rows are left out
        assert!(!md.contains("beam sine avg error"), "{md}");
        assert!(!md.contains("tracked extraction (dsp default) (square"), "{md}");
    }
}
