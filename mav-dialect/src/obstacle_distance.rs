//! OBSTACLE_DISTANCE from a measured wall plane, the way ArduPilot's proximity backend
//! (PRXn_TYPE = 2, `AP_Proximity_MAV`) and PX4's collision prevention read it: 72 horizontal
//! sectors in MAV_FRAME_BODY_FRD, sector j centred on `angle_offset + j * increment_f` degrees
//! (clockwise, 0 = forward), whole centimetres. No heap, no state.
//!
//! Per sector the distance is the range along the sector's horizontal direction s to the plane
//! with unit normal n at distance d: d / (n . s) where the direction hits the plane (n . s above
//! cos 85 deg); `max_distance + 1` ("no obstacle") where it does not or the range is beyond
//! max_distance, and for every covered sector when no wall is detected; UINT16_MAX ("unknown")
//! for the sectors outside the array's fan. ArduPilot ignores 0, UINT16_MAX and values outside
//! [min_distance, max_distance], so only hit sectors enter its boundary; it reads the element
//! count as min(360 / increment, 72).

use crate::distance_sensor::DistanceSensorConfig;
use crate::orientation::{direction_from_angles, MeasuredWall};
use crate::propsonar::{MavDistanceSensor, MavFrame, OBSTACLE_DISTANCE_DATA};

/// Elements of OBSTACLE_DISTANCE.distances.
pub const SECTORS: usize = 72;
/// "Unknown / not used" (common.xml).
pub const DISTANCE_UNKNOWN: u16 = u16::MAX;

/// Which horizontal directions the sectors cover.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectorLayout {
    /// Width of a sector (deg, > 0).
    pub increment_deg: f32,
    /// Centre of sector 0 (deg, clockwise from forward).
    pub angle_offset_deg: f32,
    /// Sectors the array covers (the rest are UINT16_MAX), at most [`SECTORS`].
    pub covered: usize,
}

impl SectorLayout {
    /// The array estimator's default fan, +-60 deg about forward, in 5-degree sectors: 25
    /// sectors centred on -60, -55, ..., +60.
    pub const FAN_60: SectorLayout =
        SectorLayout { increment_deg: 5.0, angle_offset_deg: -60.0, covered: 25 };

    /// Sectors of `increment_deg` covering +-`half_width_deg` about forward (clamped to 72).
    pub fn centred(half_width_deg: f32, increment_deg: f32) -> SectorLayout {
        let steps = libm::floorf(half_width_deg / increment_deg + 1e-4);
        let steps = if steps.is_finite() && steps > 0.0 { steps as usize } else { 0 };
        let covered = (2 * steps + 1).min(SECTORS);
        SectorLayout {
            increment_deg,
            angle_offset_deg: -(steps.min((SECTORS - 1) / 2) as f32) * increment_deg,
            covered,
        }
    }

    /// Centre of sector `j` (deg, clockwise from forward).
    pub fn sector_deg(&self, j: usize) -> f32 {
        self.angle_offset_deg + j as f32 * self.increment_deg
    }
}

impl Default for SectorLayout {
    fn default() -> Self {
        Self::FAN_60
    }
}

/// OBSTACLE_DISTANCE for one estimate: `wall` is the measured plane (None when no wall was
/// detected); limits from `config` as in DISTANCE_SENSOR; sensor type ULTRASOUND.
pub fn obstacle_distance_from_wall(
    config: &DistanceSensorConfig,
    layout: &SectorLayout,
    time_usec: u64,
    wall: Option<&MeasuredWall>,
) -> OBSTACLE_DISTANCE_DATA {
    let (min_cm, max_cm) = config.limits_cm();
    let no_obstacle = max_cm + 1;
    let mut distances = [DISTANCE_UNKNOWN; SECTORS];
    let wall = wall.filter(|w| w.is_finite());
    for (j, slot) in distances.iter_mut().enumerate().take(layout.covered.min(SECTORS)) {
        let s = direction_from_angles(layout.sector_deg(j).to_radians(), 0.0);
        *slot = match wall.and_then(|w| w.range_along(s)) {
            Some(r) => {
                let cm = libm::roundf(r * 100.0);
                if cm > f32::from(max_cm) {
                    no_obstacle
                } else {
                    (cm as u16).max(min_cm)
                }
            }
            None => no_obstacle,
        };
    }
    OBSTACLE_DISTANCE_DATA {
        time_usec,
        distances,
        min_distance: min_cm,
        max_distance: max_cm,
        sensor_type: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
        // 0: the float increment_f is used (ArduPilot and PX4 prefer it when it is nonzero).
        increment: 0,
        increment_f: layout.increment_deg,
        angle_offset: layout.angle_offset_deg,
        frame: MavFrame::MAV_FRAME_BODY_FRD,
    }
}
