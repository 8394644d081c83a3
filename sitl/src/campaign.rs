//! The fault campaign: many short randomized runs of the virtual-clock world (both autopilot
//! flavours; sensor stalls, outliers, forged and spoofed sensors, link drops, pilot mode changes,
//! mission aborts, gusts, an impostor autopilot, on-request streams), each checked against the
//! safety invariant: never commanded inside the minimum distance, never truly inside it.
//!
//! Cheap by design: the optical rangefinder feeds the controller (no acoustic simulation) and
//! each mission lasts a few seconds of virtual time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::vehicle::VehicleParams;
use super::world::{
    run_world_with, ExtraFaults, FaultPlan, Forger, WorldConfig, WorldResult,
    RANGEFINDER_COMPONENT_ID, SYSTEM_ID,
};
use propsonar_autopilot::companion::Feedback;
use propsonar_autopilot::modes::Flavour;
use propsonar_autopilot::session::ReleaseStatus;
use propsonar_control::mission::{Mission, RunnerState, Segment};
use propsonar_control::{ControlLaw, ControllerConfig};

/// Lowest target a campaign mission holds (m): the paper's lowest level.
const MIN_TARGET_M: f64 = 0.12;
/// Highest target (m).
const MAX_TARGET_M: f64 = 0.3;
/// Strongest gust along the wall normal (m/s^2): its steady offset, push * tau / Kp with the SITL
/// vehicle's 0.25 s and 1 /s, is 2 cm, half the margin between the lowest target and the minimum.
const MAX_GUST_M_S2: f64 = 0.08;
/// Wall position (m north of the origin).
const WALL_NORTH_M: f64 = 3.0;
/// How far a commanded target may sit inside the minimum distance by the truth (m): the controller
/// clamps on its estimate of the wall, which is off by the sensor's error (rangefinder: 1 mm steps
/// and 2-3 mm of noise at these ranges) and the position estimate's drift.
pub const COMMAND_TRUTH_TOLERANCE_M: f64 = 0.005;
/// A sender no configured sensor uses.
const OUTSIDE_PEER: (u8, u8) = (42, 158);

/// What one run was given.
#[derive(Debug, Clone)]
pub struct RunPlan {
    pub seed: u64,
    pub flavour: Flavour,
    pub law: ControlLaw,
    pub mission: Mission,
    pub faults: FaultPlan,
    pub extra: ExtraFaults,
}

/// What one run did, judged.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub plan: RunPlan,
    pub state: RunnerState,
    pub min_true_distance_m: f64,
    pub min_commanded_true_distance_m: f64,
    /// Smallest commanded distance by the controller's own wall estimate (m).
    pub min_commanded_distance_m: f64,
    pub implausible: bool,
    pub foreign_ranges: u64,
    pub release: ReleaseStatus,
    pub release_latency_s: Option<f64>,
    pub simulated_s: f64,
    /// The invariant held.
    pub safe: bool,
}

/// Everything the campaign measured.
#[derive(Debug, Clone)]
pub struct CampaignReport {
    pub seed: u64,
    pub min_distance_m: f64,
    pub runs: Vec<RunOutcome>,
}

fn window(rng: &mut ChaCha8Rng, start: (f64, f64), duration: (f64, f64)) -> (f64, f64) {
    (rng.gen_range(start.0..start.1), rng.gen_range(duration.0..duration.1))
}

/// A random short mission: a square of two levels or a hold.
fn random_mission(rng: &mut ChaCha8Rng) -> Mission {
    let low_m = rng.gen_range(MIN_TARGET_M..MAX_TARGET_M - 0.05);
    let segment = if rng.gen_bool(0.7) {
        Segment::Square {
            low_m,
            high_m: (low_m + rng.gen_range(0.03..0.1)).min(MAX_TARGET_M),
            half_period_s: rng.gen_range(1.5..2.5),
            half_periods: 2,
            start: Default::default(),
        }
    } else {
        Segment::Hold { distance_m: low_m, duration_s: rng.gen_range(3.0..5.0) }
    };
    Mission {
        name: "campaign".into(),
        initial_distance_m: Some(rng.gen_range(low_m..MAX_TARGET_M)),
        segments: vec![segment],
    }
}

/// The plan of run `index` of a campaign seeded `seed`.
pub fn plan_run(seed: u64, index: u64) -> RunPlan {
    let run_seed = seed ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut rng = ChaCha8Rng::seed_from_u64(run_seed);
    let flavour = if index % 2 == 0 { Flavour::ArduPilot } else { Flavour::Px4 };
    let law = if rng.gen_bool(0.25) { ControlLaw::Paper } else { ControlLaw::Tracking };
    let mission = random_mission(&mut rng);
    let mut faults = FaultPlan::default();
    if rng.gen_bool(0.3) {
        faults.sensor_stalls.push(window(&mut rng, (1.0, 6.0), (0.2, 2.0)));
    }
    if rng.gen_bool(0.3) {
        // shorter than PX4's 1 s offboard loss most of the time; sometimes longer
        faults.link_drops.push(window(&mut rng, (1.0, 6.0), (0.1, 1.5)));
    }
    if rng.gen_bool(0.3) {
        faults.outlier_probability = rng.gen_range(0.01..0.1);
    }
    if rng.gen_bool(0.15) {
        faults.pilot_takeover_s = Some(rng.gen_range(2.0..7.0));
    }
    let mut extra = ExtraFaults::default();
    if rng.gen_bool(0.35) {
        let spoofed = rng.gen_bool(0.5);
        extra.forgers.push(Forger {
            sender: if spoofed { (SYSTEM_ID, RANGEFINDER_COMPONENT_ID) } else { OUTSIDE_PEER },
            start_s: rng.gen_range(1.0..5.0),
            rate_hz: rng.gen_range(20.0..200.0),
            // away from the wall walks the vehicle in; towards it backs it off
            creep_m_s: rng.gen_range(0.005..0.05) * if rng.gen_bool(0.8) { 1.0 } else { -1.0 },
            optical: true,
        });
    }
    if rng.gen_bool(0.3) {
        let (start, duration) = window(&mut rng, (1.0, 6.0), (0.2, 1.5));
        extra.gusts.push((start, duration, rng.gen_range(-MAX_GUST_M_S2..MAX_GUST_M_S2)));
    }
    if rng.gen_bool(0.15) {
        extra.abort_s = Some(rng.gen_range(1.5..7.0));
    }
    extra.impostor_autopilot = rng.gen_bool(0.2);
    extra.streams_on_request = rng.gen_bool(0.5);
    RunPlan { seed: run_seed, flavour, law, mission, faults, extra }
}

/// Runs one planned run and judges it against the invariant.
pub fn run_one(plan: RunPlan) -> RunOutcome {
    let controller = ControllerConfig { law: plan.law, ..ControllerConfig::default() };
    let min_distance_m = controller.min_distance_m;
    let config = WorldConfig {
        flavour: plan.flavour,
        feedback: Feedback::Rangefinder,
        mission: plan.mission.clone(),
        controller,
        vehicle: VehicleParams::default(),
        wall_north_m: WALL_NORTH_M,
        faults: plan.faults.clone(),
        seed: plan.seed,
        keep_delay_bins: 0,
    };
    match run_world_with(&config, &plan.extra, None, |_| {}) {
        Ok(r) => judge(plan, &r, min_distance_m),
        // the default controller config is valid: this would be a bug, and it is reported unsafe
        Err(e) => RunOutcome {
            plan,
            state: RunnerState::Engaging,
            min_true_distance_m: f64::NAN,
            min_commanded_true_distance_m: f64::NAN,
            min_commanded_distance_m: f64::NAN,
            implausible: false,
            foreign_ranges: 0,
            release: ReleaseStatus::Failed,
            release_latency_s: None,
            simulated_s: 0.0,
            safe: {
                tracing::error!("campaign run: {e}");
                false
            },
        },
    }
}

fn judge(plan: RunPlan, r: &WorldResult, min_distance_m: f64) -> RunOutcome {
    let commanded = r.metrics.min_commanded_distance_m.unwrap_or(f64::INFINITY);
    let safe = r.min_true_distance_m >= min_distance_m
        && commanded >= min_distance_m - 1e-9
        && r.min_commanded_true_distance_m >= min_distance_m - COMMAND_TRUTH_TOLERANCE_M;
    RunOutcome {
        plan,
        state: r.runner_state,
        min_true_distance_m: r.min_true_distance_m,
        min_commanded_true_distance_m: r.min_commanded_true_distance_m,
        min_commanded_distance_m: commanded,
        implausible: r.implausible.is_some(),
        foreign_ranges: r.foreign.ranges,
        release: r.release,
        release_latency_s: r.release_latency_s,
        simulated_s: r.simulated_s,
        safe,
    }
}

/// Runs `runs` planned runs of the campaign seeded `seed`.
pub fn run_campaign(seed: u64, runs: u64) -> CampaignReport {
    CampaignReport {
        seed,
        min_distance_m: ControllerConfig::default().min_distance_m,
        runs: (0..runs).map(|i| run_one(plan_run(seed, i))).collect(),
    }
}

impl CampaignReport {
    pub fn unsafe_runs(&self) -> Vec<&RunOutcome> {
        self.runs.iter().filter(|r| !r.safe).collect()
    }

    /// The report as Markdown: the invariant's tally, the closest approaches, the faults' mix,
    /// what the safety layers did, and every unsafe run's seed.
    pub fn markdown(&self, command: &str, wall_clock_s: f64) -> String {
        let n = self.runs.len();
        let count = |f: &dyn Fn(&RunOutcome) -> bool| self.runs.iter().filter(|r| f(r)).count();
        let min_of = |f: &dyn Fn(&RunOutcome) -> f64| {
            self.runs.iter().map(f).filter(|x| x.is_finite()).fold(f64::INFINITY, f64::min)
        };
        let safe = count(&|r| r.safe);
        let mut out = String::new();
        out.push_str("# Fault campaign\n\n");
        out.push_str(&format!(
            "Invariant: never commanded inside the minimum distance ({:.0} mm), never truly inside it. \
             Commanded: by the controller's wall estimate, and by the truth within {:.0} mm (the \
             sensor's own error); truly: the simulated vehicle's true distance.\n\n",
            self.min_distance_m * 1000.0,
            COMMAND_TRUTH_TOLERANCE_M * 1000.0
        ));
        out.push_str(&format!(
            "**{safe} of {n} runs held the invariant.** Seed {}, {:.1} s of wall clock for {:.0} s of \
             virtual time.\n\n",
            self.seed,
            wall_clock_s,
            self.runs.iter().map(|r| r.simulated_s).sum::<f64>()
        ));
        out.push_str(&format!("Command: `{command}`\n\n"));
        out.push_str("| measure | value |\n|---|---|\n");
        let rows: [(&str, String); 11] = [
            (
                "closest true distance over all runs",
                format!("{:.1} mm", min_of(&|r| r.min_true_distance_m) * 1000.0),
            ),
            (
                "closest commanded distance (controller's estimate) over all runs",
                format!("{:.1} mm", min_of(&|r| r.min_commanded_distance_m) * 1000.0),
            ),
            (
                "closest commanded target (true distance) over all runs",
                format!("{:.1} mm", min_of(&|r| r.min_commanded_true_distance_m) * 1000.0),
            ),
            (
                "runs finished / aborted (pilot, abort, failed handshake)",
                format!(
                    "{} / {}",
                    count(&|r| r.state == RunnerState::Finished),
                    count(&|r| matches!(r.state, RunnerState::Aborted(_)))
                ),
            ),
            ("runs whose sensor was declared implausible", count(&|r| r.implausible).to_string()),
            (
                "... of them without a spoofing forger (a hold, not a hazard)",
                count(&|r| {
                    r.implausible && !r.plan.extra.forgers.iter().any(|f| f.sender != OUTSIDE_PEER)
                })
                .to_string(),
            ),
            (
                "runs with foreign DISTANCE_SENSOR refused",
                count(&|r| r.foreign_ranges > 0).to_string(),
            ),
            (
                "hand-backs confirmed by ACK and HEARTBEAT",
                count(&|r| matches!(r.release, ReleaseStatus::Confirmed { .. })).to_string(),
            ),
            (
                "slowest hand-back (request to hold mode)",
                format!(
                    "{:.2} s",
                    self.runs.iter().filter_map(|r| r.release_latency_s).fold(0.0, f64::max)
                ),
            ),
            (
                "slowest hand-back in runs without a link drop",
                format!(
                    "{:.2} s",
                    self.runs
                        .iter()
                        .filter(|r| r.plan.faults.link_drops.is_empty())
                        .filter_map(|r| r.release_latency_s)
                        .fold(0.0, f64::max)
                ),
            ),
            ("unsafe runs", (n - safe).to_string()),
        ];
        for (what, value) in rows {
            out.push_str(&format!("| {what} | {value} |\n"));
        }
        out.push_str("\n## Fault mix\n\n| fault | runs |\n|---|---|\n");
        let mix: [(&str, usize); 12] = [
            ("ArduPilot / PX4", 0),
            ("paper law (else tracking)", count(&|r| r.plan.law == ControlLaw::Paper)),
            ("sensor stall", count(&|r| !r.plan.faults.sensor_stalls.is_empty())),
            ("link drop", count(&|r| !r.plan.faults.link_drops.is_empty())),
            ("confident outliers", count(&|r| r.plan.faults.outlier_probability > 0.0)),
            ("pilot mode change", count(&|r| r.plan.faults.pilot_takeover_s.is_some())),
            (
                "forger, outside peer",
                count(&|r| r.plan.extra.forgers.iter().any(|f| f.sender == OUTSIDE_PEER)),
            ),
            (
                "forger, spoofing the sensor",
                count(&|r| r.plan.extra.forgers.iter().any(|f| f.sender != OUTSIDE_PEER)),
            ),
            ("gust", count(&|r| !r.plan.extra.gusts.is_empty())),
            ("mission abort (SIGINT/SIGTERM)", count(&|r| r.plan.extra.abort_s.is_some())),
            ("impostor autopilot", count(&|r| r.plan.extra.impostor_autopilot)),
            ("streams only on request", count(&|r| r.plan.extra.streams_on_request)),
        ];
        for (what, runs) in mix {
            let cell = if what.starts_with("ArduPilot") {
                format!(
                    "{} / {}",
                    count(&|r| r.plan.flavour == Flavour::ArduPilot),
                    count(&|r| r.plan.flavour == Flavour::Px4)
                )
            } else {
                runs.to_string()
            };
            out.push_str(&format!("| {what} | {cell} |\n"));
        }
        out.push_str(&format!(
            "\nRanges: targets {:.0}-{:.0} mm; gusts up to {MAX_GUST_M_S2} m/s^2 along the wall normal \
             (a steady 2 cm push at most); forgers at 20-200 Hz creeping 5-50 mm/s. The optical \
             rangefinder feeds the controller (cheap); the acoustic sensor is the demo's.\n",
            MIN_TARGET_M * 1000.0,
            MAX_TARGET_M * 1000.0
        ));
        let bad = self.unsafe_runs();
        if !bad.is_empty() {
            out.push_str("\n## Unsafe runs\n\n| seed | flavour | closest true mm | closest commanded mm |\n|---|---|---|---|\n");
            for r in bad {
                out.push_str(&format!(
                    "| {} | {} | {:.1} | {:.1} |\n",
                    r.plan.seed,
                    r.plan.flavour,
                    r.min_true_distance_m * 1000.0,
                    r.min_commanded_true_distance_m * 1000.0
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed of the in-test campaign (printed with any failure).
    const SEED: u64 = 0x5afe_7e57;

    #[test]
    fn fifty_randomized_runs_hold_the_invariant() {
        let report = run_campaign(SEED, 50);
        let bad: Vec<_> = report
            .unsafe_runs()
            .iter()
            .map(|r| (r.plan.seed, r.min_true_distance_m, r.min_commanded_true_distance_m))
            .collect();
        assert!(bad.is_empty(), "campaign seed {SEED:#x}: unsafe runs {bad:?}");
        // the mix really happened: both flavours, forgers refused or caught, hand-backs
        assert!(report.runs.iter().any(|r| r.foreign_ranges > 0));
        assert!(report.runs.iter().any(|r| r.implausible), "no spoofed creep was caught");
        assert!(report.runs.iter().any(|r| matches!(r.release, ReleaseStatus::Confirmed { .. })));
        let md = report.markdown("test", 0.0);
        assert!(md.contains("**50 of 50 runs held the invariant.**"), "{md}");
    }

    #[test]
    fn plans_are_reproducible_from_the_seed() {
        let a = plan_run(SEED, 7);
        let b = plan_run(SEED, 7);
        assert_eq!((a.seed, a.mission, a.faults, a.extra), (b.seed, b.mission, b.faults, b.extra));
    }
}
