//! The geometry file (DESIGN.md): `sound_speed_m_s`, `mics = [[x,y,z], ...]`, `[[propeller]] position`.
//!
//! Parsing is strict (unknown fields are errors) and every error is one line naming the field.

use std::path::Path;

use serde::Deserialize;

use crate::geometry::VehicleGeometry;

/// Largest number of propellers a geometry file may list (the estimator's `MAX_PROPELLERS`).
pub const MAX_PROPELLERS: usize = 8;

/// Why a geometry file was rejected; `Display` is a single line naming the file and field.
#[derive(Debug, thiserror::Error)]
pub enum GeometryFileError {
    /// The file cannot be read.
    #[error("geometry file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax error, missing field, unknown field or wrong type.
    #[error("geometry file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// One line from the TOML decoder, with the line number when known.
        message: String,
    },
    /// A field is present but its value is unusable.
    #[error("geometry file {path}: field `{field}`: {reason}")]
    Field {
        /// The file.
        path: String,
        /// The field's name.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRepr {
    sound_speed_m_s: f64,
    mics: Vec<[f64; 3]>,
    propeller: Vec<PropellerRepr>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PropellerRepr {
    position: [f64; 3],
}

/// Reads and validates a geometry file.
pub fn load_geometry(path: impl AsRef<Path>) -> Result<VehicleGeometry, GeometryFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| GeometryFileError::Read { path: name.clone(), source })?;
    parse_geometry(&text, &name)
}

/// Parses and validates geometry TOML; `name` is used in error messages.
pub fn parse_geometry(text: &str, name: &str) -> Result<VehicleGeometry, GeometryFileError> {
    let repr: FileRepr = toml::from_str(text).map_err(|e| {
        let msg = e.message().lines().next().unwrap_or("invalid TOML").trim().to_string();
        let message = match e.span() {
            Some(span) => {
                let start = span.start.min(text.len());
                let line_no = text[..start].matches('\n').count() + 1;
                // Name the key of the offending line when the decoder's message does not.
                let line = text.lines().nth(line_no - 1).unwrap_or("");
                match line.split_once('=') {
                    Some((key, _)) if !msg.contains('`') => {
                        format!("line {line_no}: field `{}`: {msg}", key.trim())
                    }
                    _ => format!("line {line_no}: {msg}"),
                }
            }
            None => msg,
        };
        GeometryFileError::Parse { path: name.to_string(), message }
    })?;
    let field = |field: &str, reason: String| GeometryFileError::Field {
        path: name.to_string(),
        field: field.to_string(),
        reason,
    };
    let c = repr.sound_speed_m_s;
    if !(c.is_finite() && (100.0..=2000.0).contains(&c)) {
        return Err(field(
            "sound_speed_m_s",
            format!("{c} is not a speed of sound (100..2000 m/s)"),
        ));
    }
    if repr.mics.len() != 2 {
        return Err(field("mics", format!("need exactly 2 microphones, got {}", repr.mics.len())));
    }
    let finite = |p: &[f64; 3]| p.iter().all(|v| v.is_finite() && v.abs() < 10.0);
    if let Some(i) = repr.mics.iter().position(|m| !finite(m)) {
        return Err(field(
            &format!("mics[{i}]"),
            "coordinates must be finite metres (< 10 m)".into(),
        ));
    }
    let spacing = ((0..3).map(|k| (repr.mics[0][k] - repr.mics[1][k]).powi(2)).sum::<f64>()).sqrt();
    if spacing < 1e-4 {
        return Err(field("mics", "the two microphones are at the same position".into()));
    }
    if repr.propeller.is_empty() || repr.propeller.len() > MAX_PROPELLERS {
        return Err(field(
            "propeller",
            format!(
                "need 1..={MAX_PROPELLERS} [[propeller]] entries, got {}",
                repr.propeller.len()
            ),
        ));
    }
    if let Some(i) = repr.propeller.iter().position(|p| !finite(&p.position)) {
        return Err(field(
            &format!("propeller[{i}].position"),
            "coordinates must be finite metres (< 10 m)".into(),
        ));
    }
    Ok(VehicleGeometry {
        sound_speed_m_s: c,
        mics: repr.mics,
        propellers: repr.propeller.into_iter().map(|p| p.position).collect(),
    })
}

/// Writes a geometry in the file format (the inverse of [`parse_geometry`]).
pub fn to_toml(geometry: &VehicleGeometry) -> String {
    let v = |p: &[f64; 3]| format!("[{}, {}, {}]", p[0], p[1], p[2]);
    let mut s = format!("sound_speed_m_s = {}\n", geometry.sound_speed_m_s);
    let mics: Vec<String> = geometry.mics.iter().map(v).collect();
    s += &format!("mics = [{}]   # ch0 = front (wall side), ch1 = rear\n", mics.join(", "));
    for p in &geometry.propellers {
        s += &format!("\n[[propeller]]\nposition = {}\n", v(p));
    }
    s
}
