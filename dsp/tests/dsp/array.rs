//! The array estimator on the analytic scene (common::scene::render_array: exact image sources of
//! a tilted plane, fractional delays): distance and wall normal over the fan, the pair as an
//! array, and the refusals.

use propsonar_dsp::array::{
    angles_from_direction, direction_from_angles, ArrayConfig, ArrayConfigError, ArrayEstimator,
    ArrayGeometry, BeamForm,
};
use propsonar_dsp::{FrameError, Geometry, MicroFft};

use crate::common::scene::{render_array, SceneSpec};
use crate::common::SEED;

const FS: f64 = 44_100.0;
const FRAME: usize = 2048;
const FRAMES: usize = 10;

type Small = ArrayEstimator<MicroFft, 2048, 512>;

fn square_geometry(side_m: f32) -> ArrayGeometry {
    let mut g = ArrayGeometry::from(&Geometry::paper_vehicle());
    let h = side_m / 2.0;
    g.mics.clear();
    for m in [[h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0], [-h, h, 0.0]] {
        g.mics.push(m).expect("4 <= 8");
    }
    g
}

/// The last estimate after FRAMES frames of a scene with the wall at (az, el, d).
fn estimate(
    geometry: &ArrayGeometry,
    form: BeamForm,
    az_deg: f32,
    el_deg: f32,
    d: f64,
) -> propsonar_dsp::array::ArrayEstimate {
    let normal = direction_from_angles(az_deg.to_radians(), el_deg.to_radians());
    let n64 = normal.map(f64::from);
    let pair = geometry.to_pair().unwrap_or_else(Geometry::paper_vehicle);
    let spec = SceneSpec {
        geometry: Geometry { propellers: geometry.propellers.clone(), ..pair },
        ..SceneSpec::broadband(Geometry::paper_vehicle(), FS, d, FRAME * FRAMES, SEED)
    };
    let mics: Vec<[f64; 3]> = geometry.mics.iter().map(|m| m.map(f64::from)).collect();
    let audio = render_array(&spec, &mics, Some((n64, d)));
    let config = ArrayConfig { beam_form: form, ..ArrayConfig::default() };
    let mut est = Box::new(Small::new(config, geometry).expect("valid"));
    let mut last = None;
    for f in 0..FRAMES {
        let frames: Vec<&[f32]> = audio.iter().map(|ch| &ch[f * FRAME..(f + 1) * FRAME]).collect();
        last = Some(est.process_frame(&frames).expect("frame"));
    }
    last.expect("frames")
}

#[test]
fn four_mics_find_distance_and_normal_of_turned_walls() {
    // A horizontal square: azimuth only (it hears +el and -el alike).
    let g = square_geometry(0.035);
    assert!(!g.resolves_elevation());
    // Up to 0.8 m: further out the images' lags hardly depend on the normal and the angle
    // loosens (a wall turned 10 deg at 1.2 m came out 9 deg off; docs/results/array-report.md).
    check_walls(
        &g,
        &[
            (0.0, 0.0, 0.5),
            (30.0, 0.0, 0.3),
            (-40.0, 0.0, 0.6),
            (45.0, 0.0, 0.1),
            (-20.0, 0.0, 0.8),
        ],
    );
}

fn check_walls(g: &ArrayGeometry, walls: &[(f32, f32, f64)]) {
    for form in [BeamForm::NullSteering, BeamForm::DelayAndSum] {
        for &(az, el, d) in walls {
            let e = estimate(g, form, az, el, d);
            let (ea, ee) = (e.azimuth_rad.to_degrees(), e.elevation_rad.to_degrees());
            let want = direction_from_angles(az.to_radians(), el.to_radians());
            let cos = e.normal.iter().zip(want).map(|(a, b)| a * b).sum::<f32>().clamp(-1.0, 1.0);
            let off_deg = cos.acos().to_degrees();
            let msg = format!("seed {SEED} {form:?} wall az {az} el {el} d {d}: got d {} az {ea:.1} el {ee:.1} ({off_deg:.1} deg off), q {}", e.distance_m, e.quality);
            assert!((f64::from(e.distance_m) - d).abs() < 0.01, "{msg}");
            assert!(off_deg < 3.0, "{msg}");
            assert!(e.detected, "{msg}");
            assert!(
                e.azimuth_var_rad2 > 0.0 && e.azimuth_var_rad2 < 0.05,
                "{msg}: {}",
                e.azimuth_var_rad2
            );
        }
    }
}

#[test]
fn the_pair_as_an_array_measures_distance_along_its_axis_only() {
    let g = ArrayGeometry::from(&Geometry::paper_vehicle());
    let e = estimate(&g, BeamForm::NullSteering, 0.0, 0.0, 0.6);
    assert!((e.distance_m - 0.6).abs() < 0.01, "seed {SEED}: {e:?}");
    let (az, el) = angles_from_direction(e.normal);
    assert_eq!((az, el), (0.0, 0.0));
    // The angle is not measured: the variance of a uniform guess over the fan (+-60 deg).
    let fan = 120f32.to_radians();
    assert!((e.azimuth_var_rad2 - fan * fan / 12.0).abs() < 1e-4, "{e:?}");
}

#[test]
fn bad_configs_and_frames_are_refused() {
    let g = square_geometry(0.035);
    let wide = ArrayConfig { fan_step_deg: 1.0, ..ArrayConfig::default() };
    assert!(matches!(Small::new(wide, &g), Err(ArrayConfigError::Fan { .. })));
    let many_bins = ArrayConfig { frame_len: 4096, ..ArrayConfig::default() };
    assert!(matches!(Small::new(many_bins, &g), Err(ArrayConfigError::Capacity { .. })));
    let alpha = ArrayConfig { csd_alpha: 0.0, ..ArrayConfig::default() };
    assert_eq!(Small::new(alpha, &g).err(), Some(ArrayConfigError::Averaging));
    let mut est = Box::new(Small::new(ArrayConfig::default(), &g).expect("valid"));
    let ok = vec![0.0f32; FRAME];
    let short = vec![0.0f32; FRAME - 1];
    let mut nan = ok.clone();
    nan[7] = f32::NAN;
    assert!(matches!(est.process_frame(&[&ok, &ok, &ok]), Err(FrameError::Length { .. })));
    assert_eq!(
        est.process_frame(&[&ok, &ok, &short, &ok]),
        Err(FrameError::Length { channel: 2, expected: FRAME, got: FRAME - 1 })
    );
    assert_eq!(
        est.process_frame(&[&ok, &nan, &ok, &ok]),
        Err(FrameError::NonFinite { channel: 1, index: 7 })
    );
    assert_eq!(est.frames_processed(), 0, "refused frames leave the state unchanged");
    let silent = est.process_frame(&[&ok, &ok, &ok, &ok]).expect("silence is a frame");
    assert!(!silent.detected && silent.distance_m.is_finite());
}

/// Delay-and-sum without the ambient null is linear in the look's steering vector, so the fast
/// scan (per-mic series, interpolated) gives the exact beam's delay series for any look, up to
/// the cubic interpolation: the leads' signs, the scale and the lag convention all agree.
#[test]
fn the_fast_scan_equals_the_exact_delay_and_sum_beam_in_every_look() {
    let g = square_geometry(0.035);
    let (normal, d) = (direction_from_angles(30f32.to_radians(), 0.0), 0.3);
    let pair = g.to_pair().unwrap_or_else(Geometry::paper_vehicle);
    let spec = SceneSpec {
        geometry: Geometry { propellers: g.propellers.clone(), ..pair },
        ..SceneSpec::broadband(Geometry::paper_vehicle(), FS, d, FRAME * FRAMES, SEED)
    };
    let mics: Vec<[f64; 3]> = g.mics.iter().map(|m| m.map(f64::from)).collect();
    let audio = render_array(&spec, &mics, Some((normal.map(f64::from), d)));
    let config = ArrayConfig {
        ambient_null: false,
        beam_form: BeamForm::DelayAndSum,
        ..ArrayConfig::default()
    };
    let mut est = Box::new(Small::new(config, &g).expect("valid"));
    for f in 0..FRAMES {
        let frames: Vec<&[f32]> = audio.iter().map(|ch| &ch[f * FRAME..(f + 1) * FRAME]).collect();
        est.process_frame(&frames).expect("frame");
    }
    for (az, el) in [(0.0f32, 0.0f32), (30.0, 0.0), (-45.0, 0.0), (60.0, 10.0), (170.0, -20.0)] {
        let u = direction_from_angles(az.to_radians(), el.to_radians());
        let (mut exact, mut fast) = (vec![0.0f32; FRAME / 2], vec![0.0f32; FRAME / 2]);
        est.series_towards(u, &mut exact);
        est.fast_series_towards(u, &mut fast);
        let top = exact[4..].iter().fold(0.0f32, |m, v| m.max(v.abs()));
        for lag in 4..FRAME / 2 - 1 {
            assert!(
                (exact[lag] - fast[lag]).abs() < 0.03 * top,
                "seed {SEED} look ({az}, {el}) lag {lag}: exact {} fast {} (max {top})",
                exact[lag],
                fast[lag]
            );
        }
    }
}
