//! The demo's run matrix (test x feedback x seed, plus the paper-law comparison and the
//! fault-injection run) and the thread pool that runs it.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use propsonar_dsp::{Extraction, Method};

use propsonar_autopilot::companion::Feedback;
use propsonar_autopilot::modes::Flavour;
use propsonar_control::mission::Mission;
use propsonar_control::{ControlLaw, ControllerConfig};
use propsonar_sitl::acoustic_sensor::{AcousticNoise, AcousticSensor};
use propsonar_sitl::sensor::WallSensor;
use propsonar_sitl::vehicle::VehicleParams;
use propsonar_sitl::world::{run_world, FaultPlan, WorldConfig, WorldResult};

/// Seeds of the three runs per cell (the paper ran each test three times).
pub const SEEDS: [u64; 3] = [1, 2, 3];
/// Wall this far north of the local origin (m).
pub const WALL_NORTH_M: f64 = 3.0;
/// Lag bins kept for the heatmaps: 176 bins at 44.1 kHz = 4 ms, about 0.7 m.
pub const HEATMAP_BINS: usize = 176;

/// Which paper test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DemoTest {
    Square,
    Sine,
    /// A short square with faults: sensor stall 2 s, outliers, a link drop.
    Faults,
}

impl DemoTest {
    pub fn name(self) -> &'static str {
        match self {
            DemoTest::Square => "square",
            DemoTest::Sine => "sine",
            DemoTest::Faults => "faults",
        }
    }

    pub fn mission(self) -> Mission {
        match self {
            DemoTest::Square => Mission::paper_square(),
            DemoTest::Sine => Mission::paper_sine(),
            DemoTest::Faults => {
                let mut m = Mission::paper_square();
                m.name = "fault-injection".into();
                if let Some(propsonar_control::mission::Segment::Square { half_periods, .. }) =
                    m.segments.first_mut()
                {
                    *half_periods = 3;
                }
                m
            }
        }
    }
}

/// Which feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DemoFeedback {
    Rangefinder,
    /// Beam method, tracked extraction (the dsp default).
    Beam,
    /// Channel method (the paper's baseline), tracked extraction.
    Channel,
    /// Beam method with the paper's extraction rule (top-3 bins, d = t c / 2): the paper's own
    /// pipeline.
    BeamPaper,
    /// Channel method with the paper's extraction rule: the baseline as the paper ran it.
    ChannelPaper,
}

impl DemoFeedback {
    pub const ALL: [DemoFeedback; 5] = [
        DemoFeedback::Rangefinder,
        DemoFeedback::Beam,
        DemoFeedback::Channel,
        DemoFeedback::BeamPaper,
        DemoFeedback::ChannelPaper,
    ];
    /// The three of the paper's tables (also flown with the paper's control law).
    pub const PAPER_TABLE: [DemoFeedback; 3] =
        [DemoFeedback::Rangefinder, DemoFeedback::Beam, DemoFeedback::Channel];

    pub fn name(self) -> &'static str {
        match self {
            DemoFeedback::Rangefinder => "rangefinder",
            DemoFeedback::Beam => "beam",
            DemoFeedback::Channel => "channel",
            DemoFeedback::BeamPaper => "beam-paper",
            DemoFeedback::ChannelPaper => "channel-paper",
        }
    }

    /// The estimator's method and extraction (None: the optical rangefinder).
    pub fn acoustic(self) -> Option<(Method, Extraction)> {
        match self {
            DemoFeedback::Rangefinder => None,
            DemoFeedback::Beam => Some((Method::Beam, Extraction::Tracked)),
            DemoFeedback::Channel => Some((Method::Channel, Extraction::Tracked)),
            DemoFeedback::BeamPaper => Some((Method::Beam, Extraction::Paper)),
            DemoFeedback::ChannelPaper => Some((Method::Channel, Extraction::Paper)),
        }
    }
}

/// One run of the matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoJob {
    pub test: DemoTest,
    pub feedback: DemoFeedback,
    pub law: ControlLaw,
    pub flavour: Flavour,
    pub seed: u64,
}

impl DemoJob {
    /// Audio seconds this job renders, as a cost estimate for scheduling and progress.
    fn cost(&self) -> f64 {
        let audio = if self.feedback == DemoFeedback::Rangefinder { 0.05 } else { 1.0 };
        self.test.mission().duration_s() * audio
    }

    pub fn label(&self) -> String {
        format!(
            "{}-{}-{}-{}-seed{}",
            self.test.name(),
            self.feedback.name(),
            law_name(self.law),
            self.flavour,
            self.seed
        )
    }
}

pub fn law_name(law: ControlLaw) -> &'static str {
    match law {
        ControlLaw::Paper => "paper",
        ControlLaw::Tracking => "tracking",
    }
}

/// A finished job.
#[derive(Debug)]
pub struct DemoOutcome {
    pub job: DemoJob,
    pub result: Result<WorldResult, String>,
    pub wall_clock_s: f64,
}

/// The full matrix: 2 tests x 5 feedbacks x 3 seeds with the default law; the paper law for the
/// paper's three feedbacks on the first seed; the fault-injection run on both flavours.
pub fn demo_jobs() -> Vec<DemoJob> {
    let mut jobs = Vec::new();
    for (i, &seed) in SEEDS.iter().enumerate() {
        for test in [DemoTest::Square, DemoTest::Sine] {
            for feedback in DemoFeedback::ALL {
                // alternate flavours across seeds so both autopilots fly every cell
                let flavour = if i % 2 == 0 { Flavour::ArduPilot } else { Flavour::Px4 };
                jobs.push(DemoJob { test, feedback, law: ControlLaw::Tracking, flavour, seed });
            }
        }
    }
    for test in [DemoTest::Square, DemoTest::Sine] {
        for feedback in DemoFeedback::PAPER_TABLE {
            jobs.push(DemoJob {
                test,
                feedback,
                law: ControlLaw::Paper,
                flavour: Flavour::ArduPilot,
                seed: SEEDS[0],
            });
        }
    }
    for flavour in [Flavour::ArduPilot, Flavour::Px4] {
        jobs.push(DemoJob {
            test: DemoTest::Faults,
            feedback: DemoFeedback::Beam,
            law: ControlLaw::Tracking,
            flavour,
            seed: 7,
        });
    }
    jobs
}

/// The faults of the fault-injection run (world time): a 2 s sensor stall at 20 s, 5 % confident
/// outliers throughout, and a 0.8 s link drop at 45 s (shorter than PX4's 1 s offboard loss).
pub fn fault_plan() -> FaultPlan {
    FaultPlan {
        sensor_stalls: vec![(20.0, 2.0)],
        link_drops: vec![(45.0, 0.8)],
        outlier_probability: 0.05,
        pilot_takeover_s: None,
    }
}

/// Runs one job.
pub fn run_job(job: &DemoJob, progress: impl FnMut(f64)) -> Result<WorldResult, String> {
    let config = WorldConfig {
        flavour: job.flavour,
        feedback: if job.feedback == DemoFeedback::Rangefinder {
            Feedback::Rangefinder
        } else {
            Feedback::Acoustic
        },
        mission: job.test.mission(),
        controller: ControllerConfig { law: job.law, ..Default::default() },
        vehicle: VehicleParams::default(),
        wall_north_m: WALL_NORTH_M,
        faults: if job.test == DemoTest::Faults { fault_plan() } else { FaultPlan::default() },
        seed: job.seed,
        keep_delay_bins: if job.seed == SEEDS[0] && job.law == ControlLaw::Tracking {
            HEATMAP_BINS
        } else {
            0
        },
    };
    let acoustic: Option<Box<dyn WallSensor>> = match job.feedback.acoustic() {
        Some((method, extraction)) => Some(Box::new(
            AcousticSensor::with_extraction(
                method,
                extraction,
                &AcousticNoise::default(),
                job.seed,
            )
            .map_err(|e| e.to_string())?,
        )),
        None => None,
    };
    run_world(&config, acoustic, progress).map_err(|e| e.to_string())
}

/// Runs `jobs` on `threads` worker threads, longest first; `progress(done_fraction)` is called
/// from the calling thread as work completes.
pub fn run_matrix(
    jobs: Vec<DemoJob>,
    threads: usize,
    mut progress: impl FnMut(f64, &str),
) -> Vec<DemoOutcome> {
    let total_cost: f64 = jobs.iter().map(DemoJob::cost).sum();
    let mut ordered = jobs;
    ordered.sort_by(|a, b| b.cost().total_cmp(&a.cost()));
    let queue = Arc::new(Mutex::new(ordered.into_iter().enumerate().collect::<VecDeque<_>>()));
    let n = queue.lock().map(|q| q.len()).unwrap_or(0);
    // progress per job in millionths of its cost
    let done: Arc<Vec<AtomicU64>> = Arc::new((0..n).map(|_| AtomicU64::new(0)).collect());
    let costs: Vec<f64> =
        queue.lock().map(|q| q.iter().map(|(_, j)| j.cost()).collect()).unwrap_or_default();
    let (tx, rx) = std::sync::mpsc::channel::<(usize, DemoOutcome)>();
    let mut handles = Vec::new();
    for _ in 0..threads.max(1) {
        let queue = Arc::clone(&queue);
        let done = Arc::clone(&done);
        let tx = tx.clone();
        handles.push(std::thread::spawn(move || loop {
            let next = queue.lock().ok().and_then(|mut q| q.pop_front());
            let Some((i, job)) = next else { break };
            let t0 = std::time::Instant::now();
            let result = run_job(&job, |f| {
                done[i].store((f.clamp(0.0, 1.0) * 1e6) as u64, Ordering::Relaxed)
            });
            done[i].store(1_000_000, Ordering::Relaxed);
            let outcome = DemoOutcome { job, result, wall_clock_s: t0.elapsed().as_secs_f64() };
            if tx.send((i, outcome)).is_err() {
                break;
            }
        }));
    }
    drop(tx);
    let mut out = Vec::with_capacity(n);
    loop {
        match rx.recv_timeout(std::time::Duration::from_millis(200)) {
            Ok((_, outcome)) => {
                let label = outcome.job.label();
                out.push(outcome);
                progress(fraction(&done, &costs, total_cost), &label);
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                progress(fraction(&done, &costs, total_cost), "")
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    for h in handles {
        let _ = h.join();
    }
    out
}

fn fraction(done: &[AtomicU64], costs: &[f64], total: f64) -> f64 {
    let sum: f64 =
        done.iter().zip(costs).map(|(d, c)| d.load(Ordering::Relaxed) as f64 * 1e-6 * c).sum();
    if total > 0.0 {
        sum / total
    } else {
        1.0
    }
}
