//! The geometry file (feature `toml`): DESIGN.md's example, a round trip, and one-line errors
//! naming the field for every bad value, unknown key and propeller count.

use propsonar_dsp::geometry_file::{parse_geometry, to_toml, GeometryFileError};
use propsonar_dsp::Geometry;

use super::common::DESIGN_GEOMETRY as DESIGN_EXAMPLE;

#[test]
fn geometry_file_parses_design_example_and_round_trips() {
    let g = parse_geometry(DESIGN_EXAMPLE, "g.toml").expect("valid");
    assert_eq!(g.propellers.len(), 2);
    assert_eq!(g.mics[1], [-0.0075, 0.0, 0.0]);
    let paper = Geometry::paper_vehicle();
    assert_eq!(parse_geometry(&to_toml(&paper), "x").expect("round trip"), paper);
}

#[test]
fn geometry_file_errors_name_the_field_in_one_line() {
    let cases = [
        (DESIGN_EXAMPLE.replace("sound_speed_m_s = 343.0", ""), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("343.0", "\"fast\""), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("343.0", "-1.0"), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("mics = [[0.0075, 0.0, 0.0], ", "mics = ["), "mics"),
        (
            DESIGN_EXAMPLE.replace("position = [-0.3575, 0.16, 0.0]", "position = [-0.3575, 0.16]"),
            "position",
        ),
        (
            DESIGN_EXAMPLE
                .replace("position = [-0.3575, 0.16, 0.0]", "positon = [-0.3575, 0.16, 0.0]"),
            "positon",
        ),
        (format!("{DESIGN_EXAMPLE}\nspeed = 3\n"), "speed"),
    ];
    for (text, field) in cases {
        let err = parse_geometry(&text, "g.toml").expect_err(field);
        let msg = err.to_string();
        assert!(msg.contains(field) && msg.contains("g.toml") && !msg.contains('\n'), "{msg}");
        assert!(matches!(err, GeometryFileError::Parse { .. } | GeometryFileError::Field { .. }));
    }
}

#[test]
fn geometry_file_rejects_bad_counts_and_ranges() {
    let nine = format!(
        "sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]\n{}",
        "[[propeller]]\nposition = [-0.3, 0.1, 0.0]\n".repeat(9)
    );
    let cases = [
        (nine, "propeller"),
        (DESIGN_EXAMPLE.replace("343.0", "5000.0"), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("343.0", "nan"), "sound_speed_m_s"),
        (DESIGN_EXAMPLE.replace("[-0.0075, 0.0, 0.0]", "[0.0075, 0.0, 0.0]"), "mics"),
        (DESIGN_EXAMPLE.replace("[-0.0075, 0.0, 0.0]", "[-75.0, 0.0, 0.0]"), "mics[1]"),
        (DESIGN_EXAMPLE.replace("[-0.3575, 0.16, 0.0]", "[-0.3575, inf, 0.0]"), "propeller[1]"),
        (
            DESIGN_EXAMPLE.replace(
                "mics = [[0.0075, 0.0, 0.0], ",
                "mics = [[0.0, 0.01, 0.0], [0.0075, 0.0, 0.0], ",
            ),
            "mics",
        ),
        (
            "sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]\n".into(),
            "propeller",
        ),
    ];
    for (text, field) in cases {
        let err = parse_geometry(&text, "g.toml").expect_err(field);
        let msg = err.to_string();
        assert!(
            msg.contains(field) && msg.contains("g.toml") && !msg.contains('\n'),
            "{field}: {msg}"
        );
    }
}
