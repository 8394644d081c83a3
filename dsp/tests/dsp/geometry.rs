//! Geometry: the echo lag follows DESIGN.md's off-axis formula, its inverse round-trips, the paper
//! vehicle shows the documented bias against 2d/c, and the TOML layout parses (feature `serde`).

use propsonar_dsp::{Geometry, GeometryError};

/// DESIGN.md: lag = (sqrt((2D + a)^2 + w^2) - sqrt(a^2 + w^2)) / c.
fn design_formula(distance_m: f64, axial_m: f64, lateral_m: f64, c: f64) -> f64 {
    (((2.0 * distance_m + axial_m).powi(2) + lateral_m.powi(2)).sqrt()
        - (axial_m.powi(2) + lateral_m.powi(2)).sqrt())
        / c
}

#[test]
fn echo_delay_matches_design_formula_for_one_propeller() {
    let mut g = Geometry::paper_vehicle();
    g.propellers.clear();
    g.propellers.push([-0.3575, 0.16, 0.0]).expect("capacity");
    for d in [0.0, 0.05, 0.3, 1.0, 2.0] {
        let got = f64::from(g.echo_delay_s(d as f32));
        let want = design_formula(d, 0.3575, 0.16, 343.0);
        assert!((got - want).abs() < 1e-8, "d={d}: {got} vs {want}");
        // at a mic: D from the mic, a from the mic
        let rear = f64::from(g.echo_delay_at_s(g.mics[1], d as f32));
        let want_rear = design_formula(d + 0.0075, 0.35, 0.16, 343.0);
        assert!((rear - want_rear).abs() < 1e-8, "rear d={d}: {rear} vs {want_rear}");
    }
}

#[test]
fn inverse_round_trips_and_is_monotonic() {
    let g = Geometry::paper_vehicle();
    let mut last = -1.0;
    for i in 0..=300 {
        let d = i as f32 * 0.01;
        let lag = g.echo_delay_s(d);
        assert!(lag > last, "lag not increasing at {d}");
        last = lag;
        let back = g.distance_from_delay_m(lag);
        assert!((back - d).abs() < 2e-5, "d={d}: {back}");
    }
    assert_eq!(g.distance_from_delay_m(-1.0), 0.0);
    assert_eq!(g.distance_from_delay_m(f32::NAN), 0.0);
}

#[test]
fn off_axis_bias_of_the_paper_vehicle() {
    // Reading the lag as 2d/c comes out short (DESIGN.md: of the order of 15 mm at 0.3 m), growing
    // with d towards (sqrt(a^2 + w^2) - a) / 2 = 17.4 mm for the front pair.
    let g = Geometry::paper_vehicle();
    let bias = |d: f32| d - g.echo_delay_s(d) * g.sound_speed_m_s / 2.0;
    let mut front = g.clone();
    front.propellers.truncate(2);
    let front_bias = front_bias_m(&front, 0.3);
    let want = 0.3 - design_formula(0.3, 0.3575, 0.16, 343.0) * 343.0 / 2.0;
    assert!((f64::from(front_bias) - want).abs() < 1e-6, "front pair bias {front_bias} vs {want}");
    assert!((0.005..0.020).contains(&bias(0.3)), "bias {}", bias(0.3));
    assert!(bias(0.1) < bias(0.3) && bias(0.3) < bias(2.0) && bias(2.0) < 0.0174);
}

fn front_bias_m(g: &Geometry, d: f32) -> f32 {
    d - g.echo_delay_s(d) * g.sound_speed_m_s / 2.0
}

#[test]
fn validation_names_the_problem() {
    let mut g = Geometry::paper_vehicle();
    assert_eq!(g.validate(), Ok(()));
    g.sound_speed_m_s = 0.0;
    assert_eq!(g.validate(), Err(GeometryError::SoundSpeed));
    g = Geometry::paper_vehicle();
    g.propellers[0][1] = f32::NAN;
    assert_eq!(g.validate(), Err(GeometryError::NonFinite));
    let dir = Geometry::paper_vehicle().propeller_direction();
    assert!(dir[0] < -0.9 && dir[1].abs() < 1e-6, "{dir:?}");
}

#[cfg(feature = "serde")]
#[test]
fn design_toml_layout_parses() {
    let g: Geometry = toml::from_str(super::common::DESIGN_GEOMETRY).expect("DESIGN.md layout");
    assert_eq!(g.propellers.len(), 2);
    assert_eq!(g.propellers[1], [-0.3575, 0.16, 0.0]);
    let back: Geometry = toml::from_str(&toml::to_string(&g).expect("serialise")).expect("parse");
    assert_eq!(back, g);
    let config: propsonar_dsp::EstimatorConfig =
        toml::from_str("method = \"channel\"\nframe_len = 1024").expect("config");
    assert_eq!(config.method, propsonar_dsp::Method::Channel);
    assert_eq!(config.csd_frames, propsonar_dsp::EstimatorConfig::default().csd_frames);
}
