//! The geometry file (DESIGN.md): `sound_speed_m_s`, `mics = [[x,y,z], [x,y,z]]`, `[[propeller]]
//! position`, read into [`Geometry`] through its serde (feature `toml`, host only). Strict: unknown
//! keys and unusable values are errors of one line naming the file and the field.

extern crate std;

use std::format;
use std::path::Path;
use std::string::{String, ToString};

use crate::geometry::{Geometry, MAX_PROPELLERS};

/// Plausible speeds of sound (m/s): below is not air, above is not a gas a drone flies in.
pub const SOUND_SPEED_RANGE_M_S: core::ops::RangeInclusive<f32> = 100.0..=2000.0;
/// Largest coordinate magnitude a geometry file may hold (m): bigger is a unit mistake.
pub const MAX_COORDINATE_M: f32 = 10.0;
/// Closest two mics may be (m): closer, the beams are numerically singular.
pub const MIN_MIC_SPACING_M: f32 = 1e-4;

/// Why a geometry file was rejected; `Display` is a single line naming the file and field.
#[derive(Debug)]
pub enum GeometryFileError {
    /// The file cannot be read.
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax error, missing field, unknown field or wrong type.
    Parse {
        /// The file.
        path: String,
        /// One line from the TOML decoder, with the line number when known.
        message: String,
    },
    /// A field is present but its value is unusable.
    Field {
        /// The file.
        path: String,
        /// The field's name.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl core::fmt::Display for GeometryFileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "geometry file {path}: {source}"),
            Self::Parse { path, message } => write!(f, "geometry file {path}: {message}"),
            Self::Field { path, field, reason } => {
                write!(f, "geometry file {path}: field `{field}`: {reason}")
            }
        }
    }
}

impl std::error::Error for GeometryFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads and validates a geometry file.
pub fn load_geometry(path: impl AsRef<Path>) -> Result<Geometry, GeometryFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| GeometryFileError::Read { path: name.clone(), source })?;
    parse_geometry(&text, &name)
}

/// Parses and validates geometry TOML; `name` is used in error messages.
pub fn parse_geometry(text: &str, name: &str) -> Result<Geometry, GeometryFileError> {
    let geometry: Geometry = toml::from_str(text).map_err(|e| GeometryFileError::Parse {
        path: name.to_string(),
        message: one_line(&e, text),
    })?;
    check_ranges(&geometry).map_err(|(field, reason)| GeometryFileError::Field {
        path: name.to_string(),
        field,
        reason,
    })?;
    Ok(geometry)
}

/// The decoder's first line, prefixed with the line number and, when the message does not name
/// it, the key of the offending line (or `propeller` for an error inside the propeller tables).
pub(crate) fn one_line(e: &toml::de::Error, text: &str) -> String {
    let msg = e.message().lines().next().unwrap_or("invalid TOML").trim().to_string();
    let Some(span) = e.span() else { return msg };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
    let key = match line.split_once('=') {
        Some((key, _)) => Some(key.trim()),
        None if line.starts_with("[[propeller]]") => Some("propeller"),
        None => None,
    };
    match key {
        Some(key) if !msg.contains('`') => format!("line {line_no}: field `{key}`: {msg}"),
        _ => format!("line {line_no}: {msg}"),
    }
}

/// The limits a file's values must respect beyond [`Geometry::validate`]: (field, reason).
fn check_ranges(g: &Geometry) -> Result<(), (String, String)> {
    let c = g.sound_speed_m_s;
    if !(c.is_finite() && SOUND_SPEED_RANGE_M_S.contains(&c)) {
        let (lo, hi) = (SOUND_SPEED_RANGE_M_S.start(), SOUND_SPEED_RANGE_M_S.end());
        return Err((
            "sound_speed_m_s".into(),
            format!("{c} is not a speed of sound ({lo}..{hi} m/s)"),
        ));
    }
    let usable = |p: &[f32; 3]| p.iter().all(|v| v.is_finite() && v.abs() < MAX_COORDINATE_M);
    let coordinates = format!("coordinates must be finite metres (< {MAX_COORDINATE_M} m)");
    if let Some(i) = g.mics.iter().position(|m| !usable(m)) {
        return Err((format!("mics[{i}]"), coordinates));
    }
    if g.mic_spacing_m() < MIN_MIC_SPACING_M {
        return Err(("mics".into(), "the two microphones are at the same position".into()));
    }
    if g.propellers.is_empty() {
        return Err((
            "propeller".into(),
            format!("need 1..={MAX_PROPELLERS} [[propeller]] entries, got 0"),
        ));
    }
    if let Some(i) = g.propellers.iter().position(|p| !usable(p)) {
        return Err((format!("propeller[{i}].position"), coordinates));
    }
    Ok(())
}

/// Writes a geometry in the file format (the inverse of [`parse_geometry`]).
pub fn to_toml(geometry: &Geometry) -> String {
    let v = |p: &[f32; 3]| format!("[{:?}, {:?}, {:?}]", p[0], p[1], p[2]);
    let [m0, m1] = &geometry.mics;
    let mut s = format!("sound_speed_m_s = {:?}\n", geometry.sound_speed_m_s);
    s += &format!("mics = [{}, {}]   # ch0 = front (wall side), ch1 = rear\n", v(m0), v(m1));
    for p in &geometry.propellers {
        s += &format!("\n[[propeller]]\nposition = {}\n", v(p));
    }
    s
}
