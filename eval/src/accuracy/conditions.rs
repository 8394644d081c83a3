//! The named test conditions of the evaluation (easy to hard) and the `--noise` spec of
//! `propsonar simulate`: presets and `key=value` modifiers applied to a scene.

use std::sync::LazyLock;

use propsonar_sim::scene::PropellerSound;
use propsonar_sim::{ActuatorNoise, NoiseColor, Reflection, Scene, SignalModel};

/// Ambient point source of the "ambient" condition, in the wall frame: 2 m back from the wall,
/// 1.5 m to the right, 0.3 m above the array (a fan or a person talking across the room).
pub const AMBIENT_POSITION_M: [f64; 3] = [-2.0, 1.5, -0.3];
/// Floor depth below the array in the "floor" condition (m).
pub const FLOOR_DEPTH_M: f64 = 1.0;
/// Amplitude reflection of the "soft" wall.
pub const SOFT_WALL_REFLECTION: f64 = 0.7;
/// Gain mismatch of the "mismatch" condition (dB, on the front mic).
pub const MIC_MISMATCH_DB: f64 = 1.0;

/// A named condition.
#[derive(Debug, Clone, Copy)]
pub struct Condition {
    /// Short name (CLI, tables).
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
    /// The noise spec that builds it.
    pub spec: &'static str,
}

/// The evaluation's conditions, easy to hard, in the order of the table in `eval/conditions.txt`
/// (its header says what each field is; a unit test checks that every row parses).
pub static CONDITIONS: LazyLock<Vec<Condition>> = LazyLock::new(|| {
    include_str!("../../conditions.txt")
        .lines()
        .filter(|line| !line.trim().is_empty() && !line.starts_with('#'))
        .filter_map(|line| {
            let mut fields = line.splitn(3, '|').map(str::trim);
            let (name, spec, description) = (fields.next()?, fields.next()?, fields.next()?);
            Some(Condition { name, description, spec })
        })
        .collect()
});

/// Looks a condition up by name (also "clean": no noise at all).
pub fn condition_spec(name: &str) -> Option<&'static str> {
    if name == "clean" {
        return Some("");
    }
    CONDITIONS.iter().find(|c| c.name == name).map(|c| c.spec)
}

/// Parses the propeller sound name used by `--source` and the eval.
pub fn parse_sound(name: &str) -> Result<PropellerSound, String> {
    match name {
        "white" => Ok(PropellerSound::White),
        "pink" => Ok(PropellerSound::Pink),
        "propeller" | "synthetic" => Ok(PropellerSound::Synthetic(Default::default())),
        "recorded" => Ok(PropellerSound::Recorded),
        other => Err(format!("unknown source '{other}' (white, pink, propeller, recorded)")),
    }
}

/// Applies a noise spec to `scene`: comma-separated condition names (see [`CONDITIONS`], "clean")
/// and `key=value` items: `snr` (dB), `self` (white|pink), `ambient` (dB), `floor` (m below),
/// `ceiling` (m above), `wall` (reflection 0..1), `shelf` (low:high:corner_hz), `mismatch` (dB),
/// `timing` (us), `actuator` (dB at 0.5 m/s), `order` (1|2). The error names the bad item.
pub fn apply_noise_spec(mut scene: Scene, spec: &str) -> Result<Scene, String> {
    let mut snr: Option<f64> = None;
    let mut color = NoiseColor::White;
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some((key, value)) = item.split_once('=') else {
            let preset = condition_spec(item).ok_or_else(|| {
                let names: Vec<&str> = CONDITIONS.iter().map(|c| c.name).collect();
                format!("--noise: unknown condition '{item}' (clean, {})", names.join(", "))
            })?;
            scene = apply_noise_spec(scene, preset)?;
            if let Some(sn) = scene.self_noise {
                snr = Some(sn.snr_db);
                color = sn.color;
            }
            continue;
        };
        let num = || {
            value
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--noise: `{key}` needs a number, got '{value}'"))
        };
        match key.trim() {
            "snr" => snr = Some(num()?),
            "self" => {
                color = match value {
                    "white" => NoiseColor::White,
                    "pink" => NoiseColor::Pink,
                    _ => {
                        return Err(format!("--noise: `self` must be white or pink, got '{value}'"))
                    }
                }
            }
            "ambient" => scene = scene.with_ambient(AMBIENT_POSITION_M, SignalModel::Pink, num()?),
            "floor" => scene = scene.with_floor(positive(key, num()?)?, Reflection::Constant(1.0)),
            "ceiling" => {
                scene = scene.with_floor(-positive(key, num()?)?, Reflection::Constant(1.0))
            }
            "wall" => scene = scene.with_wall_reflection(Reflection::Constant(unit(key, num()?)?)),
            "shelf" => {
                let parts: Vec<f64> = value.split(':').filter_map(|v| v.parse().ok()).collect();
                let [low, high, corner_hz] = parts[..] else {
                    return Err(format!("--noise: `shelf` is low:high:corner_hz, got '{value}'"));
                };
                scene = scene.with_wall_reflection(Reflection::Shelf {
                    low: unit(key, low)?,
                    high: unit(key, high)?,
                    corner_hz: positive(key, corner_hz)?,
                });
            }
            "mismatch" => {
                let timing = scene.mics.first().map_or(0.0, |m| m.timing_offset_s);
                scene = scene.with_mic_mismatch(num()?, timing);
            }
            "timing" => {
                let gain = scene.mics.first().map_or(0.0, |m| m.gain_db);
                scene = scene.with_mic_mismatch(gain, num()? * 1e-6);
            }
            "actuator" => scene = scene.with_actuator(ActuatorNoise::arm_mount(num()?)),
            "order" => {
                scene.image_order = match value {
                    "1" => 1,
                    "2" => 2,
                    _ => return Err(format!("--noise: `order` must be 1 or 2, got '{value}'")),
                }
            }
            other => return Err(format!("--noise: unknown key `{other}`")),
        }
    }
    if let Some(snr_db) = snr {
        scene = scene.with_self_noise(color, snr_db);
    }
    Ok(scene)
}

fn positive(key: &str, v: f64) -> Result<f64, String> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("--noise: `{key}` must be > 0, got {v}"))
    }
}

fn unit(key: &str, v: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("--noise: `{key}` must be within 0..1, got {v}"))
    }
}

#[cfg(test)]
mod table_tests {
    use super::*;

    #[test]
    fn every_row_of_the_conditions_table_parses_and_builds_a_scene() {
        let rows = include_str!("../../conditions.txt")
            .lines()
            .filter(|line| !line.trim().is_empty() && !line.starts_with('#'))
            .count();
        assert_eq!(CONDITIONS.len(), rows);
        let mut names: Vec<&str> = CONDITIONS.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), rows, "condition names are unique");
        for c in CONDITIONS.iter() {
            assert!(!c.description.is_empty(), "{}", c.name);
            apply_noise_spec(Scene::paper_vehicle(&PropellerSound::White), c.spec).expect(c.name);
        }
    }
}
