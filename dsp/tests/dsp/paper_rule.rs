//! `paper` extraction returns exactly what the paper's rule gives on the delay series: of the top
//! three delay bins in the search range, the one nearest the previous choice, d = t_d c / 2. The
//! rule is re-implemented here from the paper's text and run beside the estimator.

use crate::common::scene::{render, SceneSpec};
use crate::common::SEED;
use propsonar_dsp::{Estimator, EstimatorConfig, Extraction, Geometry, Method, MicroFft};

const N: usize = 2048;
const FS: f64 = 44_100.0;

/// The paper's rule from its text, on a plain slice.
fn paper_rule(series: &[f32], lo: usize, hi: usize, previous: Option<usize>) -> usize {
    let mut bins: Vec<usize> = (lo..=hi).collect();
    bins.sort_by(|&a, &b| series[b].total_cmp(&series[a]).then(a.cmp(&b)));
    let top = &bins[..3];
    match previous {
        None => top[0],
        Some(p) => *top.iter().min_by_key(|&&b| b.abs_diff(p)).expect("three bins"),
    }
}

fn run(method: Method) {
    let geometry = Geometry::paper_vehicle();
    let config =
        EstimatorConfig { method, extraction: Extraction::Paper, ..EstimatorConfig::default() };
    let c = geometry.sound_speed_m_s;
    let mut est = Estimator::<MicroFft>::new(config, &geometry).expect("config");
    let (lo, hi) = est.search_bins();
    assert_eq!(lo, (2.0 * 0.04 / c * FS as f32).ceil() as usize);
    let mut previous = None;
    // the wall moves: 0.15 m, then 0.45 m, then 0.25 m
    for (segment, d) in [0.15, 0.45, 0.25].into_iter().enumerate() {
        let mics =
            render(&SceneSpec::broadband(geometry.clone(), FS, d, N * 10, SEED + segment as u64));
        for f in 0..10 {
            let e = est
                .process_frame(&mics[0][f * N..(f + 1) * N], &mics[1][f * N..(f + 1) * N])
                .expect("frame");
            let bin = paper_rule(est.delay_series(), lo, hi, previous);
            previous = Some(bin);
            let delay_s = bin as f32 / FS as f32;
            assert_eq!(e.delay_s, delay_s, "{method:?} d={d} frame {f} (seed {SEED:#x})");
            assert_eq!(e.distance_m, delay_s * c / 2.0, "{method:?} d={d} frame {f}");
        }
        // Once settled on a clean echo, the rule reads the (off-axis, hence short) lag as 2d/c:
        // it underestimates by the geometry bias, which `tracked` removes.
        let e = est.process_frame(&mics[0][..N], &mics[1][..N]).expect("frame");
        previous = Some((e.delay_s * FS as f32).round() as usize);
        // beam: the array centre's lag; channel: the positive lobe of its doublet is the front mic's
        let at = if method == Method::Channel { geometry.mics[0] } else { geometry.array_centre() };
        let rule_d = geometry.echo_delay_at_s(at, d as f32) * c / 2.0;
        // one lag bin is c / (2 fs) = 3.9 mm; the doublet's lobes overlap and push each other apart
        let slack = if method == Method::Channel { 0.010 } else { 0.006 };
        assert!(
            (e.distance_m - rule_d).abs() <= slack,
            "{method:?} d={d}: paper {} vs 2d/c-rule on the true lag {rule_d}",
            e.distance_m
        );
    }
}

#[test]
fn paper_mode_is_the_papers_rule_beam() {
    run(Method::Beam);
}

#[test]
fn paper_mode_is_the_papers_rule_channel() {
    run(Method::Channel);
}
