//! The geometry file for arrays: the same TOML as the two-mic file (DESIGN.md) with 2..=8 entries
//! in `mics` (channel order), read into [`ArrayGeometry`] (feature `toml`, host only). Strict like
//! the two-mic reader: unknown keys, a wrong count or unusable values are one-line errors naming
//! the file and the field. A two-mic file reads the same through either reader.

extern crate std;

use std::format;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use serde::Deserialize;

use super::geometry::{ArrayGeometry, MAX_MICS, MIN_MICS};
use crate::geometry::MAX_PROPELLERS;
use crate::geometry_file::{
    one_line, GeometryFileError, MAX_COORDINATE_M, MIN_MIC_SPACING_M, SOUND_SPEED_RANGE_M_S,
};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ArrayFile {
    sound_speed_m_s: f32,
    mics: Vec<Vec<f32>>,
    #[serde(default)]
    propeller: Vec<PropellerTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PropellerTable {
    position: Vec<f32>,
}

/// Reads and validates an array geometry file.
pub fn load_array_geometry(path: impl AsRef<Path>) -> Result<ArrayGeometry, GeometryFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| GeometryFileError::Read { path: name.clone(), source })?;
    parse_array_geometry(&text, &name)
}

/// Parses and validates array geometry TOML; `name` is used in error messages.
pub fn parse_array_geometry(text: &str, name: &str) -> Result<ArrayGeometry, GeometryFileError> {
    let file: ArrayFile = toml::from_str(text).map_err(|e| GeometryFileError::Parse {
        path: name.to_string(),
        message: one_line(&e, text),
    })?;
    let field = |field: String, reason: String| GeometryFileError::Field {
        path: name.to_string(),
        field,
        reason,
    };
    let c = file.sound_speed_m_s;
    if !(c.is_finite() && SOUND_SPEED_RANGE_M_S.contains(&c)) {
        let (lo, hi) = (SOUND_SPEED_RANGE_M_S.start(), SOUND_SPEED_RANGE_M_S.end());
        return Err(field(
            "sound_speed_m_s".into(),
            format!("{c} is not a speed of sound ({lo}..{hi} m/s)"),
        ));
    }
    if !(MIN_MICS..=MAX_MICS).contains(&file.mics.len()) {
        return Err(field(
            "mics".into(),
            format!("need {MIN_MICS}..={MAX_MICS} microphones, got {}", file.mics.len()),
        ));
    }
    if file.propeller.is_empty() || file.propeller.len() > MAX_PROPELLERS {
        return Err(field(
            "propeller".into(),
            format!(
                "need 1..={MAX_PROPELLERS} [[propeller]] entries, got {}",
                file.propeller.len()
            ),
        ));
    }
    let point = |name: String, v: &[f32]| -> Result<[f32; 3], GeometryFileError> {
        let usable = v.iter().all(|c| c.is_finite() && c.abs() < MAX_COORDINATE_M);
        match v {
            [x, y, z] if usable => Ok([*x, *y, *z]),
            [_, _, _] => Err(field(
                name,
                format!("coordinates must be finite metres (< {MAX_COORDINATE_M} m)"),
            )),
            _ => Err(field(name, format!("need 3 coordinates [x, y, z], got {}", v.len()))),
        }
    };
    let mut geometry = ArrayGeometry {
        sound_speed_m_s: c,
        mics: heapless::Vec::new(),
        propellers: heapless::Vec::new(),
    };
    for (i, m) in file.mics.iter().enumerate() {
        // Counts checked above: the pushes cannot fail.
        let _ = geometry.mics.push(point(format!("mics[{i}]"), m)?);
    }
    for (i, p) in file.propeller.iter().enumerate() {
        let _ = geometry.propellers.push(point(format!("propeller[{i}].position"), &p.position)?);
    }
    for (i, a) in geometry.mics.iter().enumerate() {
        for (j, b) in geometry.mics.iter().enumerate().skip(i + 1) {
            let d = super::geometry::norm(super::geometry::sub(*a, *b));
            if d < MIN_MIC_SPACING_M {
                return Err(field(
                    "mics".into(),
                    format!("microphones {i} and {j} are at the same position"),
                ));
            }
        }
    }
    Ok(geometry)
}

/// Writes an array geometry in the file format (the inverse of [`parse_array_geometry`]).
pub fn array_to_toml(geometry: &ArrayGeometry) -> String {
    let v = |p: &[f32; 3]| format!("[{:?}, {:?}, {:?}]", p[0], p[1], p[2]);
    let mics: Vec<String> = geometry.mics.iter().map(v).collect();
    let mut s = format!("sound_speed_m_s = {:?}\n", geometry.sound_speed_m_s);
    s += &format!("mics = [{}]   # channel i = mics[i]\n", mics.join(", "));
    for p in &geometry.propellers {
        s += &format!("\n[[propeller]]\nposition = {}\n", v(p));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Geometry;
    use crate::geometry_file::{parse_geometry, to_toml};

    const SQUARE: &str = "sound_speed_m_s = 343.0\n\
        mics = [[0.0175, 0.0175, 0.0], [0.0175, -0.0175, 0.0], [-0.0175, -0.0175, 0.0], [-0.0175, 0.0175, 0.0]]\n\
        [[propeller]]\nposition = [-0.3575, -0.16, 0.0]\n";

    #[test]
    fn a_pair_reads_the_same_through_both_readers_and_round_trips() {
        let pair = Geometry::paper_vehicle();
        let text = to_toml(&pair);
        let array = parse_array_geometry(&text, "pair.toml").expect("a pair is an array");
        assert_eq!(array.to_pair(), Some(parse_geometry(&text, "pair.toml").expect("pair")));
        let square = parse_array_geometry(SQUARE, "square.toml").expect("square");
        assert_eq!(square.mics.len(), 4);
        assert_eq!(parse_array_geometry(&array_to_toml(&square), "x").expect("round trip"), square);
    }

    #[test]
    fn bad_files_are_one_line_errors_naming_the_field() {
        let one = SQUARE.replace(
            "[[0.0175, 0.0175, 0.0], [0.0175, -0.0175, 0.0], [-0.0175, -0.0175, 0.0], [-0.0175, 0.0175, 0.0]]",
            "[[0.0, 0.0, 0.0]]",
        );
        let nine: Vec<String> = (0..9).map(|i| format!("[{}.0e-2, 0.0, 0.0]", i)).collect();
        let nine = SQUARE.replace(
            "[[0.0175, 0.0175, 0.0], [0.0175, -0.0175, 0.0], [-0.0175, -0.0175, 0.0], [-0.0175, 0.0175, 0.0]]",
            &format!("[{}]", nine.join(", ")),
        );
        let cases = [
            (one, "field `mics`: need 2..=8 microphones, got 1"),
            (nine, "field `mics`: need 2..=8 microphones, got 9"),
            (
                SQUARE.replace("[-0.0175, 0.0175, 0.0]]", "[-0.0175, 0.0175]]"),
                "field `mics[3]`: need 3",
            ),
            (
                SQUARE.replace(
                    "[0.0175, -0.0175, 0.0], [-0.0175, -0.0175, 0.0]",
                    "[0.0175, 0.0175, 0.0], [-0.0175, -0.0175, 0.0]",
                ),
                "microphones 0 and 1 are at the same position",
            ),
            (SQUARE.replace("343.0", "3.0"), "field `sound_speed_m_s`"),
            (
                SQUARE.replace("[[propeller]]\nposition = [-0.3575, -0.16, 0.0]\n", ""),
                "field `propeller`: need 1..=8",
            ),
            (SQUARE.replace("-0.3575", "99.0"), "field `propeller[0].position`"),
            (format!("{SQUARE}colour = 3\n"), "colour"),
        ];
        for (text, want) in cases {
            let e = parse_array_geometry(&text, "g.toml").expect_err(want).to_string();
            assert!(e.starts_with("geometry file g.toml: "), "{e}");
            assert!(e.contains(want), "{e} does not contain {want}");
            assert!(!e.contains('\n'), "one line: {e}");
        }
    }
}
