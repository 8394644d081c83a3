//! The geometry files shipped in examples/geometry/ (embedded, so the evaluation runs from any
//! directory), read by the dsp's array reader, and their simulator form.

use propsonar_dsp::array::geometry_file::parse_array_geometry;
use propsonar_dsp::array::ArrayGeometry;
use propsonar_sim::VehicleGeometry;

/// One shipped geometry: short name (tables, CLI) and the file's text.
#[derive(Debug, Clone, Copy)]
pub struct Shipped {
    /// "pair", "triangle", "square".
    pub name: &'static str,
    /// File name under examples/geometry/.
    pub file: &'static str,
    text: &'static str,
}

/// The shipped geometries, fewest mics first.
pub const SHIPPED: [Shipped; 3] = [
    Shipped {
        name: "pair",
        file: "paper-pair.toml",
        text: include_str!("../../../examples/geometry/paper-pair.toml"),
    },
    Shipped {
        name: "triangle",
        file: "triangle-35mm.toml",
        text: include_str!("../../../examples/geometry/triangle-35mm.toml"),
    },
    Shipped {
        name: "square",
        file: "square-35mm.toml",
        text: include_str!("../../../examples/geometry/square-35mm.toml"),
    },
];

/// The shipped geometry called `name`, parsed.
pub fn load(name: &str) -> Result<ArrayGeometry, String> {
    let s = SHIPPED
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| format!("unknown array geometry '{name}' (pair, triangle, square)"))?;
    parse_array_geometry(s.text, s.file).map_err(|e| e.to_string())
}

/// The simulator's geometry of `g` (each f32 widened through its decimal form, as the two-mic
/// conversion in propsonar_sim::dsp_geometry does).
pub fn vehicle(g: &ArrayGeometry) -> VehicleGeometry {
    let widen = |v: f32| v.to_string().parse::<f64>().unwrap_or(f64::from(v));
    let point = |p: &[f32; 3]| p.map(widen);
    VehicleGeometry {
        sound_speed_m_s: widen(g.sound_speed_m_s),
        mics: g.mics.iter().map(point).collect(),
        propellers: g.propellers.iter().map(point).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_dsp::Geometry;

    #[test]
    fn the_shipped_files_parse_and_the_pair_is_the_papers() {
        for s in SHIPPED {
            let g = load(s.name).expect(s.file);
            assert!(g.validate().is_ok(), "{}", s.file);
            let c = g.centre();
            assert!(c.iter().all(|v| v.abs() < 1e-5), "{} is centred: {c:?}", s.file);
        }
        assert_eq!(load("pair").expect("pair").to_pair(), Some(Geometry::paper_vehicle()));
        assert_eq!(load("triangle").expect("triangle").mics.len(), 3);
        let square = load("square").expect("square");
        assert_eq!(square.mics.len(), 4);
        assert!(square.resolves_direction());
        assert_eq!(vehicle(&square).mics[0], [0.0175, 0.0175, 0.0]);
        assert!(load("hexagon").is_err());
    }
}
