//! The simulated sensor's true wall distance, reported beside its readings on real-autopilot runs
//! (`sitl --sensor-only`) so that `propsonar mission` can log and judge against the truth as the
//! in-process demo does: NAMED_VALUE_FLOAT "SIM_TRUTH" (metres) from the sensor's own id, sent
//! only while the wall is placed from the simulator's true state. Logged and judged only, never
//! used for control.

use propsonar_dialect::propsonar::{MavMessage, NAMED_VALUE_FLOAT_DATA};

/// NAMED_VALUE_FLOAT.name of the true distance (NUL-padded to 10 bytes on the wire).
pub const TRUTH_NAME: &[u8] = b"SIM_TRUTH";
/// A truth older than this is not logged (s): a few of the sensor's frames.
pub const TRUTH_FRESH_S: f64 = 0.5;

/// The true distance `distance_m` as NAMED_VALUE_FLOAT "SIM_TRUTH".
pub fn truth_message(time_boot_ms: u32, distance_m: f64) -> MavMessage {
    let mut name = [0u8; 10];
    name[..TRUTH_NAME.len()].copy_from_slice(TRUTH_NAME);
    MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
        time_boot_ms,
        value: distance_m as f32,
        name: name.into(),
    })
}

/// The true distance, if `message` is a "SIM_TRUTH" report.
pub fn truth_from(message: &MavMessage) -> Option<f64> {
    let MavMessage::NAMED_VALUE_FLOAT(m) = message else { return None };
    let name: &[u8] = m.name.as_ref();
    let len = name.iter().position(|&b| b == 0).unwrap_or(name.len());
    (&name[..len] == TRUTH_NAME && m.value.is_finite()).then_some(f64::from(m.value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_other_names_are_not_truth() {
        assert_eq!(truth_from(&truth_message(5, 0.125)), Some(f64::from(0.125f32)));
        let MavMessage::NAMED_VALUE_FLOAT(mut m) = truth_message(5, 0.125) else { unreachable!() };
        let mut other = [0u8; 10];
        other[..9].copy_from_slice(b"SIM_TRUTX");
        m.name = other.into();
        assert_eq!(truth_from(&MavMessage::NAMED_VALUE_FLOAT(m)), None);
        assert_eq!(truth_from(&truth_message(5, f64::NAN)), None);
    }
}
