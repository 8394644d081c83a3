//! The static-distance matrix: for every (condition, source, distance) one rendered scene, run
//! through every estimator configuration; |error| statistics per (condition, source, distance,
//! configuration) and the reach of each (condition, source, configuration).

use propsonar_dsp::EstimatorConfig;
use propsonar_sim::Motion;

use super::conditions::CONDITIONS;
use super::parallel::par_map;
use super::run::run_estimator;
use super::scenes::{geometry, render, scene, seed, SOURCES};
use super::stats::{reach_m, ErrorStats};

/// What to run.
#[derive(Debug, Clone)]
pub struct MatrixSpec {
    /// Condition names.
    pub conditions: Vec<&'static str>,
    /// Source names.
    pub sources: Vec<&'static str>,
    /// Wall distances (m).
    pub distances_m: Vec<f64>,
    /// (label, config) pairs run on every scene.
    pub configs: Vec<(String, EstimatorConfig)>,
    /// Rendered length per scene (s).
    pub duration_s: f64,
    /// Estimates before this time (s) are the averages filling up and are not scored.
    pub settle_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// One scored point.
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixRow {
    /// Condition name.
    pub condition: String,
    /// Source name.
    pub source: String,
    /// True wall distance (m).
    pub distance_m: f64,
    /// Configuration label.
    pub config: String,
    /// |error| statistics.
    pub stats: ErrorStats,
}

/// Reach of one (condition, source, configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    /// Condition name.
    pub condition: String,
    /// Source name.
    pub source: String,
    /// Configuration label.
    pub config: String,
    /// Reach (m), 0 when already 0.05 m fails.
    pub reach_m: f64,
}

/// Runs the matrix; `progress(done, total)` after each scene.
pub fn run_matrix(
    spec: &MatrixSpec,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<Vec<MatrixRow>, String> {
    let mut jobs = Vec::new();
    // Seeds from the positions in the full lists, so a subset run renders the same audio.
    let index_of = |list: &[&str], name: &str| list.iter().position(|x| *x == name).unwrap_or(99);
    let names: Vec<&str> = CONDITIONS.iter().map(|c| c.name).collect();
    for c in &spec.conditions {
        let ci = index_of(&names, c);
        for s in &spec.sources {
            let si = index_of(&SOURCES, s);
            for (di, &d) in spec.distances_m.iter().enumerate() {
                jobs.push((ci, si, di, *c, *s, d));
            }
        }
    }
    let g = geometry();
    let results = par_map(
        &jobs,
        spec.threads,
        |&(ci, si, di, condition, source, d)| -> Result<Vec<MatrixRow>, String> {
            let sc = scene(source, condition)?;
            let [front, rear] =
                render(sc, seed(&[ci, si, di]), &Motion::Constant(d), spec.duration_s)
                    .map_err(|e| e.to_string())?;
            let mut rows = Vec::new();
            for (label, config) in &spec.configs {
                let run = run_estimator(&front, &rear, config, &g, None, |_| {})
                    .map_err(|e| e.to_string())?;
                let errors: Vec<f64> = run
                    .estimates
                    .iter()
                    .filter(|e| e.time_s >= spec.settle_s)
                    .map(|e| f64::from(e.estimate.distance_m) - d)
                    .collect();
                rows.push(MatrixRow {
                    condition: condition.to_string(),
                    source: source.to_string(),
                    distance_m: d,
                    config: label.clone(),
                    stats: ErrorStats::from_errors(&errors),
                });
            }
            Ok(rows)
        },
        progress,
    );
    let mut rows = Vec::new();
    for r in results {
        rows.extend(r?);
    }
    Ok(rows)
}

/// The reach of every (condition, source, configuration) present in `rows`, in first-seen order.
pub fn reaches(rows: &[MatrixRow]) -> Vec<Reach> {
    let mut keys: Vec<(String, String, String)> = Vec::new();
    for r in rows {
        let k = (r.condition.clone(), r.source.clone(), r.config.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(condition, source, config)| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.condition == condition && r.source == source && r.config == config)
                .map(|r| (r.distance_m, r.stats.within))
                .collect();
            Reach { reach_m: reach_m(&pts), condition, source, config }
        })
        .collect()
}

/// CSV of the rows.
pub fn rows_csv(rows: &[MatrixRow]) -> String {
    let mut s = String::from("condition,source,distance_m,config,estimates,median_abs_error_mm,p90_abs_error_mm,within_20mm\n");
    for r in rows {
        s += &format!(
            "{},{},{:.3},{},{},{:.1},{:.1},{:.3}\n",
            r.condition,
            r.source,
            r.distance_m,
            r.config,
            r.stats.count,
            r.stats.median_m * 1e3,
            r.stats.p90_m * 1e3,
            r.stats.within
        );
    }
    s
}
