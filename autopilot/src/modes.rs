//! What the companion knows about ArduPilot and PX4 modes: flavour from HEARTBEAT.autopilot, the
//! custom_mode numbers of the modes we use, and which mode takes companion setpoints.
//!
//! ArduCopter custom modes (ArduCopter/mode.h): STABILIZE 0, GUIDED 4, LOITER 5, RTL 6, LAND 9,
//! BRAKE 17. PX4 packs custom_mode as main_mode << 16 | sub_mode << 24 (px4_custom_mode.h):
//! POSCTL 3, AUTO 4 (sub LOITER 3), OFFBOARD 6; DO_SET_MODE takes the main mode in param2 and the
//! sub mode in param3.

use propsonar_dialect::propsonar::MavAutopilot;

/// Which autopilot the vehicle runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Flavour {
    #[cfg_attr(feature = "clap", value(name = "ardupilot"))]
    ArduPilot,
    Px4,
}

impl std::fmt::Display for Flavour {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Flavour::ArduPilot => "ardupilot",
            Flavour::Px4 => "px4",
        })
    }
}

impl Flavour {
    /// From HEARTBEAT.autopilot; `None` for anything that is not an ArduPilot or PX4 autopilot
    /// (ground stations, companions and sensors send MAV_AUTOPILOT_INVALID).
    pub fn from_autopilot(autopilot: MavAutopilot) -> Option<Self> {
        match autopilot {
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Flavour::ArduPilot),
            MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Flavour::Px4),
            _ => None,
        }
    }

    /// HEARTBEAT.autopilot for this flavour.
    pub fn autopilot(self) -> MavAutopilot {
        match self {
            Flavour::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            Flavour::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        }
    }
}

/// ArduCopter GUIDED.
pub const ARDUCOPTER_GUIDED: u32 = 4;
/// ArduCopter LOITER (position hold).
pub const ARDUCOPTER_LOITER: u32 = 5;
/// ArduCopter BRAKE.
pub const ARDUCOPTER_BRAKE: u32 = 17;
/// PX4 main mode POSCTL.
pub const PX4_MAIN_POSCTL: u8 = 3;
/// PX4 main mode AUTO.
pub const PX4_MAIN_AUTO: u8 = 4;
/// PX4 AUTO sub mode LOITER (hold).
pub const PX4_SUB_AUTO_LOITER: u8 = 3;
/// PX4 main mode OFFBOARD.
pub const PX4_MAIN_OFFBOARD: u8 = 6;

/// PX4's custom_mode word for a main/sub mode pair.
pub fn px4_custom_mode(main: u8, sub: u8) -> u32 {
    (u32::from(main) << 16) | (u32::from(sub) << 24)
}

/// PX4 main mode from a custom_mode word.
pub fn px4_main_mode(custom_mode: u32) -> u8 {
    ((custom_mode >> 16) & 0xFF) as u8
}

/// The mode a flavour takes companion setpoints in, as a custom_mode word.
pub fn companion_custom_mode(flavour: Flavour) -> u32 {
    match flavour {
        Flavour::ArduPilot => ARDUCOPTER_GUIDED,
        Flavour::Px4 => px4_custom_mode(PX4_MAIN_OFFBOARD, 0),
    }
}

/// A position-hold mode to hand back to at the end of a mission, as a custom_mode word.
pub fn hold_custom_mode(flavour: Flavour) -> u32 {
    match flavour {
        Flavour::ArduPilot => ARDUCOPTER_LOITER,
        Flavour::Px4 => px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER),
    }
}

/// The hold mode to ask for when [`hold_custom_mode`] is refused: ArduCopter BRAKE (needs no
/// position estimate quality check like LOITER's), PX4 POSCTL.
pub fn fallback_hold_custom_mode(flavour: Flavour) -> u32 {
    match flavour {
        Flavour::ArduPilot => ARDUCOPTER_BRAKE,
        Flavour::Px4 => px4_custom_mode(PX4_MAIN_POSCTL, 0),
    }
}

/// Whether a HEARTBEAT custom_mode is the companion mode (GUIDED / OFFBOARD).
pub fn is_companion_mode(flavour: Flavour, custom_mode: u32) -> bool {
    match flavour {
        Flavour::ArduPilot => custom_mode == ARDUCOPTER_GUIDED,
        Flavour::Px4 => px4_main_mode(custom_mode) == PX4_MAIN_OFFBOARD,
    }
}

/// DO_SET_MODE param2 and param3 for a custom_mode word.
pub fn set_mode_params(flavour: Flavour, custom_mode: u32) -> (f32, f32) {
    match flavour {
        Flavour::ArduPilot => (custom_mode as f32, 0.0),
        Flavour::Px4 => {
            (f32::from(px4_main_mode(custom_mode)), f32::from(((custom_mode >> 24) & 0xFF) as u8))
        }
    }
}

/// The custom_mode word a DO_SET_MODE asks for (inverse of [`set_mode_params`]).
pub fn custom_mode_from_params(flavour: Flavour, param2: f32, param3: f32) -> Option<u32> {
    let as_u8 = |x: f32| (x.is_finite() && (0.0..=255.0).contains(&x)).then_some(x as u8);
    match flavour {
        Flavour::ArduPilot => (0.0..1e6).contains(&param2).then_some(param2 as u32),
        Flavour::Px4 => Some(px4_custom_mode(as_u8(param2)?, as_u8(param3)?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_custom_mode_packs_main_and_sub_like_px4() {
        // PX4 AUTO.LOITER is 0x0304_0000 in HEARTBEAT (main 4 << 16, sub 3 << 24).
        assert_eq!(hold_custom_mode(Flavour::Px4), 0x0304_0000);
        assert_eq!(companion_custom_mode(Flavour::Px4), 6 << 16);
        assert!(is_companion_mode(Flavour::Px4, 6 << 16));
        let (p2, p3) = set_mode_params(Flavour::Px4, hold_custom_mode(Flavour::Px4));
        assert_eq!((p2, p3), (4.0, 3.0));
        assert_eq!(custom_mode_from_params(Flavour::Px4, p2, p3), Some(0x0304_0000));
        assert!(is_companion_mode(Flavour::ArduPilot, 4));
        assert!(!is_companion_mode(Flavour::ArduPilot, 5));
    }
}
