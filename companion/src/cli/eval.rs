//! `propsonar eval`: the accuracy evaluation of issue 3 on simulated scenes. Writes
//! `eval-report.md`, CSVs and PNGs into `--out` (docs/results/ for the committed full run).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use propsonar_dsp::EstimatorConfig;

use crate::cli::{parse_threads, progress_bar, show_progress, CliError};
use propsonar_eval::accuracy::conditions::CONDITIONS;
use propsonar_eval::accuracy::heatmaps::{ramp_heatmaps, ramp_share, RAMP_FROM_M, RAMP_TO_M};
use propsonar_eval::accuracy::matrix::{
    reaches, rows_csv, run_matrix, MatrixRow, MatrixSpec, Reach,
};
use propsonar_eval::accuracy::paper_figure::{draw_paper_figure, run_paper_cases};
use propsonar_eval::accuracy::parallel::par_map;
use propsonar_eval::accuracy::report::{
    distance_table, draw_distance_figure, draw_step_figure, fmt_reach, paper_table, reach_table,
};
use propsonar_eval::accuracy::scenes::{config, method_label, METHODS, SOURCES};
use propsonar_eval::accuracy::stats::{REACH_FROM_M, REACH_SHARE, TOLERANCE_M};
use propsonar_eval::accuracy::step::{run_step, StepRun, STEP_AT_S, STEP_FROM_M, STEP_TO_M};
use propsonar_eval::accuracy::variants::{beam_designs, rate_hz, window_s, windows};

/// Distances of the full distance test (issue 3: 0.04 to 2.0 m).
const FULL_DISTANCES_M: [f64; 19] = [
    0.04, 0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8,
    2.0,
];
/// Distances of `--quick`.
const QUICK_DISTANCES_M: [f64; 6] = [0.05, 0.1, 0.3, 0.7, 1.2, 2.0];
/// Distances for the design and window comparisons (full run).
const DESIGN_DISTANCES_M: [f64; 10] = [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.4, 1.7, 2.0];
/// Issue 3 targets (recorded propeller noise).
const TARGET_BEAM_SNR20_M: f64 = 2.0;
const TARGET_BEAM_HARD_M: f64 = 1.0;
const TARGET_CHANNEL_SNR20_M: f64 = 0.2;
const TARGET_STEP_S: f64 = 0.5;
/// The moving-wall score of the window table counts the ramp up to this distance (m).
const RAMP_SCORE_MAX_M: f64 = 1.5;

/// Sections of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Section {
    /// The paper's simulation figure.
    Paper,
    /// Distance test: conditions x sources x distances x methods; reach.
    Distance,
    /// Estimate rate and audio window of frame/averaging choices.
    Window,
    /// Step response 0.3 -> 0.8 m.
    Step,
    /// Beam designs and weightings.
    Design,
    /// Delay-time heatmaps of a ramp through the range.
    Heatmap,
    /// Microphone arrays (2, 3, 4 mics): reach matrix, wall-angle sweep, look-direction maps
    /// (docs/results/array-*; not in the default run).
    Array,
}

/// Arguments of `propsonar eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory (default: docs/results for the full run, target/eval-quick with --quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Small version: fewer distances, recorded props only, snr20 and hard (about a minute).
    #[arg(long)]
    pub quick: bool,
    /// Run only these sections (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub only: Vec<Section>,
    /// Worker threads, 1 to 256.
    #[arg(long, default_value_t = 2, value_parser = parse_threads)]
    pub threads: usize,
    /// Conditions of the ramp heatmaps (default: snr20 and hard; hard only with --quick).
    #[arg(long, value_delimiter = ',')]
    pub heatmap_conditions: Vec<String>,
    /// Distance test: only these conditions (default: all; snr20 and hard with --quick).
    #[arg(long, value_delimiter = ',')]
    pub conditions: Vec<String>,
    /// Distance test: only these sources (default: all; recorded with --quick).
    #[arg(long, value_delimiter = ',')]
    pub sources: Vec<String>,
    /// Estimator config TOML (any EstimatorConfig field, e.g. `adaptive_csd_frames = 48`) that the
    /// four method/extraction configs start from instead of the default (method and extraction
    /// are set per config). Use with `--out` elsewhere than docs/results.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The names in `wanted` (each must be one of `known`), or `default` when none were given.
fn pick(
    flag: &str,
    wanted: &[String],
    known: &[&'static str],
    default: Vec<&'static str>,
) -> Result<Vec<&'static str>, CliError> {
    if wanted.is_empty() {
        return Ok(default);
    }
    wanted
        .iter()
        .map(|w| {
            known.iter().copied().find(|k| k == w).ok_or_else(|| {
                CliError::input(format!("{flag}: unknown name '{w}' ({})", known.join(", ")))
            })
        })
        .collect()
}

/// The `--config` TOML as an estimator config, validated.
fn load_config(path: &Path) -> Result<EstimatorConfig, CliError> {
    let bad = |e: String| CliError::input(format!("--config {}: {e}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let config: EstimatorConfig = toml::from_str(&text)
        .map_err(|e| bad(e.message().lines().next().unwrap_or("invalid TOML").to_string()))?;
    config.validate().map_err(|e| bad(e.to_string()))?;
    Ok(config)
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), CliError> {
    std::fs::write(dir.join(name), text)
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", dir.join(name).display())))
}

fn rt(e: impl std::fmt::Display) -> CliError {
    CliError::Runtime(anyhow::anyhow!("{e}"))
}

/// What one `propsonar eval` run does, checked before any work starts: the output directory
/// exists and every name given on the command line is known.
struct Plan {
    out: PathBuf,
    quick: bool,
    threads: usize,
    sections: Vec<Section>,
    /// Conditions and sources of the distance test.
    conditions: Vec<&'static str>,
    sources: Vec<&'static str>,
    heatmap_conditions: Vec<&'static str>,
    /// The four method/extraction pairs, labelled.
    method_configs: Vec<(String, EstimatorConfig)>,
    started: Instant,
}

impl Plan {
    fn new(args: &Args) -> Result<Self, CliError> {
        let out = args.out.clone().unwrap_or_else(|| {
            PathBuf::from(if args.quick { "target/eval-quick" } else { "docs/results" })
        });
        let all_conditions: Vec<&'static str> = CONDITIONS.iter().map(|c| c.name).collect();
        let conditions = pick(
            "--conditions",
            &args.conditions,
            &all_conditions,
            if args.quick { vec!["snr20", "hard"] } else { all_conditions.clone() },
        )?;
        let sources = pick(
            "--sources",
            &args.sources,
            &SOURCES,
            if args.quick { vec!["recorded"] } else { SOURCES.to_vec() },
        )?;
        let heatmap_conditions = pick(
            "--heatmap-conditions",
            &args.heatmap_conditions,
            &all_conditions,
            if args.quick { vec!["hard"] } else { vec!["snr20", "hard"] },
        )?;
        let base = args.config.as_deref().map(load_config).transpose()?;
        std::fs::create_dir_all(&out)
            .map_err(|e| CliError::input(format!("--out {}: {e}", out.display())))?;
        Ok(Plan {
            out,
            quick: args.quick,
            threads: args.threads,
            sections: args.only.clone(),
            conditions,
            sources,
            heatmap_conditions,
            method_configs: METHODS
                .iter()
                .map(|&(m, x)| {
                    let c = match &base {
                        Some(b) => EstimatorConfig { method: m, extraction: x, ..b.clone() },
                        None => config(m, x),
                    };
                    (method_label(m, x), c)
                })
                .collect(),
            started: Instant::now(),
        })
    }

    fn wants(&self, section: Section) -> bool {
        // The array evaluation writes its own report and runs only when asked for.
        (self.sections.is_empty() && section != Section::Array) || self.sections.contains(&section)
    }

    fn method_labels(&self) -> Vec<String> {
        self.method_configs.iter().map(|c| c.0.clone()).collect()
    }

    /// The report's file name: a partial run must not overwrite the full report.
    fn report_name(&self) -> String {
        if self.sections.is_empty() {
            "eval-report.md".to_string()
        } else {
            let names: Vec<String> =
                self.sections.iter().map(|s| format!("{s:?}").to_lowercase()).collect();
            format!("eval-report-{}.md", names.join("-"))
        }
    }
}

/// Runs `propsonar eval`: each wanted section appends its part of the report.
pub fn run(args: Args) -> Result<(), CliError> {
    let plan = Plan::new(&args)?;
    let mut md = intro(plan.quick);
    type Step = fn(&Plan) -> Result<String, CliError>;
    let steps: [(Section, Step); 7] = [
        (Section::Paper, paper_section),
        (Section::Distance, distance_section),
        (Section::Window, window_section),
        (Section::Step, step_section),
        (Section::Design, design_section),
        (Section::Heatmap, heatmap_section),
        (Section::Array, array_section),
    ];
    for (section, step) in steps {
        if plan.wants(section) {
            md += &step(&plan)?;
        }
    }
    let _ = writeln!(
        md,
        "\n_Run time: {:.0} s on {} thread(s)._",
        plan.started.elapsed().as_secs_f64(),
        plan.threads
    );
    let report = plan.report_name();
    write(&plan.out, &report, &md)?;
    eprintln!(
        "eval: wrote {} ({:.0} s)",
        plan.out.join(&report).display(),
        plan.started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The report's title, what accuracy and reach mean, and the list of conditions.
fn intro(quick: bool) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# propsonar evaluation{}\n\nGenerated by `propsonar eval{}` (propsonar-sim scenes, propsonar-dsp estimator, 44.1 kHz, \
         N = 2048 unless stated). Accuracy = |estimate - true wall distance|; an estimate is good within {:.0} mm. \
         Reach = largest tested distance d such that every tested distance in [{REACH_FROM_M} m, d] has >= {:.0} % of its \
         estimates good. Vehicle: the paper's (mics 15 mm apart on x, four 205 mm props 350 mm behind the rear mic at \
         y = +-0.16 m, rear pair 0.32 m further back).\n",
        if quick { " (quick)" } else { "" },
        if quick { " --quick" } else { "" },
        TOLERANCE_M * 1e3,
        REACH_SHARE * 100.0
    );
    let _ = writeln!(md, "Conditions:\n");
    for c in CONDITIONS.iter() {
        let _ = writeln!(md, "- `{}`: {} (`--noise {}`)", c.name, c.description, c.spec);
    }
    md.push('\n');
    md
}

/// The paper's simulation figure and its table.
fn paper_section(plan: &Plan) -> Result<String, CliError> {
    eprintln!("eval: paper figure");
    let cases = run_paper_cases(1).map_err(rt)?;
    draw_paper_figure(&plan.out.join("eval-paper-sim.png"), &cases).map_err(rt)?;
    Ok(format!(
        "## The paper's simulation (Fig. 4)\n\n![paper figure](eval-paper-sim.png)\n\nDelay series averaged over 3 s \
         after 1 s of warm-up; envelope = |analytic signal|; peak searched beyond 0.3 ms.\n\n{}\n",
        paper_table(&cases)
    ))
}

/// The distance test: conditions x sources x distances x methods; reach, figures and targets.
fn distance_section(plan: &Plan) -> Result<String, CliError> {
    let spec = MatrixSpec {
        conditions: plan.conditions.clone(),
        sources: plan.sources.clone(),
        distances_m: if plan.quick {
            QUICK_DISTANCES_M.to_vec()
        } else {
            FULL_DISTANCES_M.to_vec()
        },
        configs: plan.method_configs.clone(),
        duration_s: if plan.quick { 2.5 } else { 4.0 },
        settle_s: if plan.quick { 1.0 } else { 1.5 },
        threads: plan.threads,
    };
    eprintln!(
        "eval: distance test, {} scenes",
        spec.conditions.len() * spec.sources.len() * spec.distances_m.len()
    );
    let bar = progress_bar();
    let rows = run_matrix(&spec, |done, total| {
        show_progress(bar.as_ref(), done as f64 / total.max(1) as f64, "distance test");
    })
    .map_err(rt)?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    write(&plan.out, "eval-distance.csv", &rows_csv(&rows))?;
    let r = reaches(&rows);
    let mut csv = String::from("condition,source,config,reach_m\n");
    for x in &r {
        let _ = writeln!(csv, "{},{},{},{:.3}", x.condition, x.source, x.config, x.reach_m);
    }
    write(&plan.out, "eval-reach.csv", &csv)?;
    let labels = plan.method_labels();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## Distance test and reach\n\n{} s per scene, scored after {} s (the averages filling up), one estimate per \
         2048-sample frame (21.5 Hz). Full numbers: `eval-distance.csv` (median, p90, share within 20 mm per \
         condition, source, distance and method), `eval-reach.csv`.\n\n### Reach\n\n{}",
        spec.duration_s,
        spec.settle_s,
        reach_table(&r, &spec.sources, &spec.conditions, &labels)
    );
    for src in &spec.sources {
        for p90 in [false, true] {
            let name = format!("eval-distance-{src}-{}.png", if p90 { "p90" } else { "share" });
            draw_distance_figure(&plan.out.join(&name), &rows, src, &spec.conditions, &labels, p90)
                .map_err(rt)?;
            let _ = writeln!(md, "![{name}]({name})\n");
        }
    }
    for c in ["snr20", "hard"] {
        if spec.conditions.contains(&c) && spec.sources.contains(&"recorded") {
            let _ = writeln!(
                md,
                "### Recorded props, {c}, per distance\n\n{}",
                distance_table(&rows, "recorded", c, &labels)
            );
        }
    }
    md += &targets(&r, &rows);
    Ok(md)
}

/// Estimate rate and audio window of the frame/averaging choices.
fn window_section(plan: &Plan) -> Result<String, CliError> {
    eprintln!("eval: rate and window");
    let configs = windows();
    let spec = MatrixSpec {
        conditions: vec!["snr20"],
        sources: vec!["recorded"],
        distances_m: if plan.quick { vec![0.3, 1.2] } else { vec![0.1, 0.3, 0.7, 1.2, 1.6, 2.0] },
        configs: configs.clone(),
        duration_s: 3.0,
        settle_s: 1.5,
        threads: plan.threads,
    };
    let rows = run_matrix(&spec, |_, _| {}).map_err(rt)?;
    let seeds = if plan.quick { 1 } else { 3 };
    let steps = run_step("recorded", "snr20", &configs, seeds, plan.threads).map_err(rt)?;
    let ramps: Vec<f64> = par_map(
        &configs,
        plan.threads,
        |(_, c)| ramp_share("recorded", "snr20", c, RAMP_SCORE_MAX_M),
        |_, _| {},
    )
    .into_iter()
    .collect::<Result<_, _>>()
    .map_err(rt)?;
    let (table, csv) = window_table(&configs, &rows, &steps, &ramps);
    write(&plan.out, "eval-window.csv", &csv)?;
    Ok(format!(
        "## Estimate rate and audio window\n\nRecorded props, snr20. The window is the age of the oldest audio in an \
         estimate: frame + (K - 1) hops for a K-frame boxcar; for the exponential average (alpha = 2/(K+1)) the span \
         holding 95 % of the weight. Requirement: >= 10 Hz and <= 0.5 s.\n\n{table}\n"
    ))
}

/// The window comparison as a markdown table and as eval-window.csv, one row per config.
fn window_table(
    configs: &[(String, EstimatorConfig)],
    rows: &[MatrixRow],
    steps: &[StepRun],
    ramps: &[f64],
) -> (String, String) {
    let mut table = String::from(
        "| config | rate (Hz) | oldest audio in an estimate (s) | within 20 mm, mean over distances | reach | step settle, worst (s) | moving wall: within 20 mm |\n|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "config,rate_hz,window_s,mean_within_20mm,reach_m,step_settle_worst_s,ramp_within_20mm\n",
    );
    let r = reaches(rows);
    for ((label, c), ramp) in configs.iter().zip(ramps) {
        let mine: Vec<&MatrixRow> = rows.iter().filter(|x| x.config == *label).collect();
        let mean = mine.iter().map(|x| x.stats.within).sum::<f64>() / mine.len().max(1) as f64;
        let reach = r.iter().find(|x| x.config == *label).map_or(0.0, |x| x.reach_m);
        let settle = worst_settle(steps, label);
        let _ = writeln!(
            table,
            "| {label} | {:.1} | {:.2} | {:.0} % | {} | {} | {:.0} % |",
            rate_hz(c),
            window_s(c),
            mean * 100.0,
            fmt_reach(reach),
            settle.map_or("never".into(), |s| format!("{s:.2}")),
            ramp * 100.0
        );
        let _ = writeln!(
            csv,
            "{label},{:.2},{:.3},{:.3},{reach:.3},{},{ramp:.3}",
            rate_hz(c),
            window_s(c),
            mean,
            settle.map_or(-1.0, |s| s)
        );
    }
    (table, csv)
}

/// The step response 0.3 -> 0.8 m in snr20 and hard: settle times, figures, eval-step.csv.
fn step_section(plan: &Plan) -> Result<String, CliError> {
    eprintln!("eval: step test");
    let seeds = if plan.quick { 1 } else { 5 };
    let mut table = String::from(
        "| props / condition | config | settle median (s) | settle worst (s) |\n|---|---|---|---|\n",
    );
    let mut csv = String::from("source,condition,config,seed,settle_s\n");
    let mut figures = String::new();
    for (src, cond) in [("recorded", "snr20"), ("recorded", "hard")] {
        let runs = run_step(src, cond, &plan.method_configs, seeds, plan.threads).map_err(rt)?;
        for r in &runs {
            let _ = writeln!(
                csv,
                "{src},{cond},{},{},{}",
                r.config,
                r.seed,
                r.settle_s.map_or(-1.0, |s| s)
            );
        }
        for label in &plan.method_labels() {
            let mut s: Vec<f64> = runs
                .iter()
                .filter(|r| r.config == *label)
                .map(|r| r.settle_s.unwrap_or(f64::INFINITY))
                .collect();
            s.sort_by(f64::total_cmp);
            let fmt = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "never".into() };
            let _ = writeln!(
                table,
                "| {src} / {cond} | {label} | {} | {} |",
                fmt(s[s.len() / 2]),
                fmt(s[s.len() - 1])
            );
        }
        let name = format!("eval-step-{cond}.png");
        let title =
            format!("Step {STEP_FROM_M} -> {STEP_TO_M} m at {STEP_AT_S} s, {src} props, {cond}");
        draw_step_figure(&plan.out.join(&name), &runs, STEP_AT_S, STEP_FROM_M, STEP_TO_M, &title)
            .map_err(rt)?;
        figures += &format!("![{name}]({name})\n\n");
    }
    write(&plan.out, "eval-step.csv", &csv)?;
    Ok(format!(
        "## Step response\n\nWall jumps from {STEP_FROM_M} m to {STEP_TO_M} m at {STEP_AT_S} s; settle = time from the \
         step until every later estimate is within 20 mm of {STEP_TO_M} m ({seeds} seeds). Target: <= {TARGET_STEP_S} s.\n\n{table}\n{figures}\n"
    ))
}

/// Beam designs and weightings on recorded props in snr20, snr10 and hard; the best by score.
fn design_section(plan: &Plan) -> Result<String, CliError> {
    eprintln!("eval: beam designs");
    let mut configs = beam_designs();
    if plan.quick {
        configs.truncate(3);
    }
    let spec = MatrixSpec {
        conditions: vec!["snr20", "snr10", "hard"],
        sources: vec!["recorded"],
        distances_m: if plan.quick { vec![0.1, 0.7, 1.5] } else { DESIGN_DISTANCES_M.to_vec() },
        configs: configs.clone(),
        duration_s: 3.0,
        settle_s: 1.5,
        threads: plan.threads,
    };
    let rows = run_matrix(&spec, |_, _| {}).map_err(rt)?;
    write(&plan.out, "eval-design.csv", &rows_csv(&rows))?;
    let (table, best) = design_table(&configs, &rows);
    Ok(format!(
        "## Beam design and weighting\n\nbeam/tracked, recorded props; the dsp default is `differential+scot` (Tukey window, \
         auto peak, remove-even, exponential x6, propellers looked at along -x, 20 dB compensation); every other row changes \
         one thing from it (or steering x weighting; `differential+trace` is the paper's design). Score = the sum of the reaches \
         and mean shares of snr20, snr10 and hard; ties go to the first listed. **Best: `{best}`.** Full numbers: `eval-design.csv`.\n\n{table}\n"
    ))
}

/// The design comparison table and the label of the best-scoring design (first on ties).
fn design_table(configs: &[(String, EstimatorConfig)], rows: &[MatrixRow]) -> (String, String) {
    let r = reaches(rows);
    let mut table = String::from(
        "| design | reach snr20 | reach snr10 | reach hard | within 20 mm snr20 (mean) | within 20 mm snr10 (mean) | within 20 mm hard (mean) |\n|---|---|---|---|---|---|---|\n",
    );
    let mut best: Option<(f64, String)> = None;
    for (label, _) in configs {
        let reach = |c: &str| {
            r.iter().find(|x| x.config == *label && x.condition == c).map_or(0.0, |x| x.reach_m)
        };
        let mean = |c: &str| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|x| x.config == *label && x.condition == c)
                .map(|x| x.stats.within)
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let score = ["snr20", "snr10", "hard"].iter().map(|c| reach(c) + mean(c)).sum::<f64>();
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, label.clone()));
        }
        let _ = writeln!(
            table,
            "| {label} | {} | {} | {} | {:.0} % | {:.0} % | {:.0} % |",
            fmt_reach(reach("snr20")),
            fmt_reach(reach("snr10")),
            fmt_reach(reach("hard")),
            mean("snr20") * 100.0,
            mean("snr10") * 100.0,
            mean("hard") * 100.0
        );
    }
    (table, best.map(|b| b.1).unwrap_or_default())
}

/// Delay-time heatmaps of a ramp through the range, tracked extraction of each method.
fn heatmap_section(plan: &Plan) -> Result<String, CliError> {
    eprintln!("eval: heatmaps");
    let mut md = format!(
        "## Delay-time heatmaps\n\nRecorded props, wall ramping {RAMP_FROM_M} -> {RAMP_TO_M} m at 0.1 m/s; colour = \
         |delay series| normalised per frame above the minimum lag; red = true echo lag; white = estimates.\n\n"
    );
    let configs: Vec<(String, EstimatorConfig)> =
        plan.method_configs.iter().filter(|(l, _)| l.ends_with("tracked")).cloned().collect();
    for c in &plan.heatmap_conditions {
        for name in ramp_heatmaps(&plan.out, "recorded", c, &configs).map_err(rt)? {
            let _ = writeln!(md, "![{name}]({name})\n");
        }
    }
    Ok(md)
}

/// The array evaluation (issue 16): its own report, array-report.md, linked from this one.
fn array_section(plan: &Plan) -> Result<String, CliError> {
    propsonar_eval::array::report::run_array_eval(&plan.out, plan.quick, plan.threads)
        .map_err(rt)?;
    Ok("## Microphone arrays\n\nSee [array-report.md](array-report.md).\n".to_string())
}

fn worst_settle(steps: &[StepRun], label: &str) -> Option<f64> {
    let mine: Vec<&StepRun> = steps.iter().filter(|s| s.config == label).collect();
    if mine.iter().any(|s| s.settle_s.is_none()) {
        return None;
    }
    mine.iter()
        .filter_map(|s| s.settle_s)
        .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
}

/// The targets checked against the reach table (recorded props).
fn targets(r: &[Reach], rows: &[MatrixRow]) -> String {
    let get = |c: &str, cfg: &str| {
        r.iter()
            .find(|x| x.source == "recorded" && x.condition == c && x.config == cfg)
            .map(|x| x.reach_m)
    };
    let mark = |ok: bool| if ok { "met" } else { "**missed**" };
    let mut s = String::from("### Targets (recorded propeller noise)\n\n");
    let check = |s: &mut String, what: &str, got: Option<f64>, want: f64| {
        if let Some(g) = got {
            let _ = writeln!(
                s,
                "- {what}: {} (target >= {want} m): {}",
                fmt_reach(g),
                mark(g + 1e-9 >= want)
            );
        }
    };
    check(&mut s, "beam/tracked reach at snr20", get("snr20", "beam/tracked"), TARGET_BEAM_SNR20_M);
    check(&mut s, "beam/tracked reach in hard", get("hard", "beam/tracked"), TARGET_BEAM_HARD_M);
    check(
        &mut s,
        "channel/paper reach at snr20",
        get("snr20", "channel/paper"),
        TARGET_CHANNEL_SNR20_M,
    );
    check(
        &mut s,
        "channel/tracked reach at snr20",
        get("snr20", "channel/tracked"),
        TARGET_CHANNEL_SNR20_M,
    );
    // Beam better than channel everywhere: per (condition, source, extraction), beam reach >= channel
    // reach, and beam's share within 20 mm >= channel's at every distance.
    let mut worse = Vec::new();
    for b in r.iter().filter(|x| x.config.starts_with("beam")) {
        let chan = b.config.replace("beam", "channel");
        if let Some(c) = r
            .iter()
            .find(|x| x.condition == b.condition && x.source == b.source && x.config == chan)
        {
            if b.reach_m < c.reach_m {
                worse.push(format!(
                    "{} {} {}: reach {} < channel {}",
                    b.source,
                    b.condition,
                    b.config,
                    fmt_reach(b.reach_m),
                    fmt_reach(c.reach_m)
                ));
            }
        }
    }
    let mut share_worse = 0;
    let mut total = 0;
    for b in rows.iter().filter(|x| x.config.starts_with("beam")) {
        let chan = b.config.replace("beam", "channel");
        if let Some(c) = rows.iter().find(|x| {
            x.condition == b.condition
                && x.source == b.source
                && x.config == chan
                && x.distance_m == b.distance_m
        }) {
            total += 1;
            if b.stats.within + 1e-9 < c.stats.within {
                share_worse += 1;
            }
        }
    }
    let _ = writeln!(
        s,
        "- beam better than channel everywhere: {} (reach lower in {} of {} cases{}; share within 20 mm lower at {share_worse} of {total} points)\n",
        mark(worse.is_empty() && share_worse == 0),
        worse.len(),
        r.iter().filter(|x| x.config.starts_with("beam")).count(),
        if worse.is_empty() { String::new() } else { format!(": {}", worse.join("; ")) }
    );
    s
}
