//! Hostile numbers in every numeric field of a mission TOML and of the controller config: each is
//! either refused with an error or accepted with a bounded mission the controller flies without
//! a panic or a non-finite setpoint. 0, negatives, NaN, infinities, 1e20 and 1e-20, exhaustively
//! per field, then random values in random fields with proptest.

use proptest::prelude::*;

use propsonar_control::mission::metrics::mission_metrics;
use propsonar_control::mission::segments::{MAX_LEVELS, MAX_MISSION_S};
use propsonar_control::mission::Mission;
use propsonar_control::{
    ControllerConfig, Instant, LocalPosition, RangeSample, SetpointKind, VehicleStatus,
    WallHoldController,
};

const EXTREMES: [f64; 9] =
    [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e20, 1e-20, -1e20, 4e9];

/// One mission per segment kind, with the numeric fields named.
const MISSIONS: [(&str, &[&str]); 5] = [
    ("[[segment]]\nkind = \"hold\"\ndistance_m = 0.2\nduration_s = 2.0\n", &["distance_m", "duration_s"]),
    ("[[segment]]\nkind = \"step\"\ndistance_m = 0.2\nduration_s = 2.0\n", &["distance_m", "duration_s"]),
    (
        "[[segment]]\nkind = \"square\"\nlow_m = 0.12\nhigh_m = 0.2\nhalf_period_s = 1.0\nhalf_periods = 4\n",
        &["low_m", "high_m", "half_period_s", "half_periods"],
    ),
    (
        "[[segment]]\nkind = \"sine\"\ncentre_m = 0.2\namplitude_m = 0.03\nperiod_s = 2.0\ncycles = 1.5\n",
        &["centre_m", "amplitude_m", "period_s", "cycles"],
    ),
    ("[[segment]]\nkind = \"ramp\"\nfrom_m = 0.2\nto_m = 0.3\nduration_s = 2.0\n", &["from_m", "to_m", "duration_s"]),
];

/// A TOML literal for `v` (TOML spells the non-finite floats nan / inf / -inf).
fn toml_number(v: f64) -> String {
    toml::Value::Float(v).to_string()
}

/// `text` with `field`'s value replaced by `value` (integers stay integers where they are whole).
fn with_field(text: &str, field: &str, value: f64) -> String {
    let literal = if field == "half_periods" && value.fract() == 0.0 && value.is_finite() {
        format!("{value:.0}")
    } else {
        toml_number(value)
    };
    text.lines()
        .map(|l| {
            if l.starts_with(&format!("{field} =")) {
                format!("{field} = {literal}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// An accepted mission must be bounded and evaluable.
fn check_accepted_mission(m: &Mission) {
    let d = m.duration_s();
    assert!(d.is_finite() && d > 0.0 && d <= MAX_MISSION_S, "duration {d}");
    assert!(m.step_windows().len() as u64 <= MAX_LEVELS);
    for t in [-1.0, 0.0, d / 3.0, d, d + 1.0] {
        let target = m.target_at(t);
        assert!(target.distance_m.is_finite() && target.rate_m_s.is_finite(), "{target:?}");
    }
    let metrics = mission_metrics(m, &[]);
    assert!(metrics.min_distance_m.is_none());
}

fn mission_case(base: &str, field: &str, value: f64) {
    let initial = "name = \"x\"\ninitial_distance_m = 0.2\n";
    let text = with_field(&format!("{initial}{base}"), field, value);
    if let Ok(m) = Mission::parse(&text, "x.toml") {
        check_accepted_mission(&m);
    }
    let text = with_field(&format!("{initial}{base}"), "initial_distance_m", value);
    if let Ok(m) = Mission::parse(&text, "x.toml") {
        check_accepted_mission(&m);
    }
}

#[test]
fn every_mission_field_with_every_extreme_is_refused_or_bounded() {
    for (base, fields) in MISSIONS {
        for field in fields {
            for v in EXTREMES {
                mission_case(base, field, v);
            }
        }
    }
    // the issue's case, explicitly
    let issue = with_field(&with_field(MISSIONS[2].0, "half_period_s", 1e-9), "half_periods", 1e9);
    assert!(Mission::parse(&format!("name = \"x\"\n{issue}"), "x").is_err());
}

/// Every numeric field of the controller config, by name, as TOML.
fn config_fields() -> Vec<String> {
    let value = toml::Value::try_from(ControllerConfig::default()).expect("serialises");
    let table = value.as_table().expect("a table");
    table.iter().filter(|(_, v)| v.is_float() || v.is_integer()).map(|(k, _)| k.clone()).collect()
}

/// Builds the config with `field = value`; when valid, flies the controller a little.
fn config_case(field: &str, value: f64) {
    let mut table = toml::Value::try_from(ControllerConfig::default()).expect("serialises");
    let is_int = table.get(field).is_some_and(toml::Value::is_integer);
    let replacement = if is_int && value.is_finite() && value.fract() == 0.0 && value.abs() < 9e18 {
        toml::Value::Integer(value as i64)
    } else {
        toml::Value::Float(value)
    };
    table.as_table_mut().expect("table").insert(field.to_string(), replacement);
    let Ok(config) = table.try_into::<ControllerConfig>() else { return };
    let Ok(mut c) = WallHoldController::new(config) else { return };
    fly_a_little(&mut c);
}

/// `t_s` seconds on the test's virtual clock.
fn at(t_s: f64) -> Instant {
    Instant::from_secs_f64(t_s)
}

fn fly_a_little(c: &mut WallHoldController) {
    let mut north = 2.8;
    c.handle_attitude(at(0.0), 0.0);
    for i in 0..200 {
        let t = f64::from(i) * 0.05;
        c.handle_position(
            at(t),
            LocalPosition { position_ned_m: [north, 0.0, -1.0], velocity_ned_m_s: [0.0; 3] },
        );
        c.handle_range(
            at(t),
            RangeSample { distance_m: 3.0 - north, quality: 90, variance_m2: None },
        );
        if i == 2 {
            c.start(at(t));
        }
        c.handle_status(at(t), VehicleStatus { armed: true, companion_mode: i > 10 });
        if let Some(sp) = c.poll_setpoint(at(t)) {
            match sp.kind {
                SetpointKind::Position { body_offset_m, target_ned_m } => {
                    assert!(
                        body_offset_m.iter().chain(&target_ned_m).all(|v| v.is_finite()),
                        "{sp:?}"
                    );
                    north += body_offset_m[0] * 0.1;
                }
                SetpointKind::Velocity { forward_m_s, .. } => assert!(forward_m_s.is_finite()),
            }
            assert!(3.0 - north > 0.0, "flew into the wall");
        }
    }
}

#[test]
fn every_controller_field_with_every_extreme_is_refused_or_flies_finite() {
    let fields = config_fields();
    assert!(fields.len() >= 20, "{fields:?}");
    for field in &fields {
        for v in EXTREMES {
            config_case(field, v);
        }
    }
    // out-of-range values are refused by name
    let e = WallHoldController::new(ControllerConfig { max_step_m: 1e20, ..Default::default() })
        .expect_err("refused");
    assert!(e.to_string().contains("max_step_m"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha, ..ProptestConfig::default() })]

    #[test]
    fn random_values_in_random_mission_fields(kind in 0usize..5, field in 0usize..4, v in prop_oneof![any::<f64>(), -1e3f64..1e3, proptest::sample::select(EXTREMES.to_vec())]) {
        let (base, fields) = MISSIONS[kind];
        mission_case(base, fields[field % fields.len()], v);
    }

    #[test]
    fn random_values_in_random_controller_fields(field in 0usize..64, v in prop_oneof![any::<f64>(), -1e3f64..1e3, proptest::sample::select(EXTREMES.to_vec())]) {
        let fields = config_fields();
        config_case(&fields[field % fields.len()], v);
    }
}
