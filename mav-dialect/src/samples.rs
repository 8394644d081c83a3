//! Sample messages with every field set (nonzero last fields, so MAVLink 2 truncates nothing):
//! the examples (peer-test frames, link budget) and the tests encode these same values. Not
//! defaults for a sensor: see `distance_sensor` and `heartbeat` for what the firmware sends.

use crate::propsonar::{
    PropsonarExtraction, PropsonarMethod, PropsonarStatusFlags, DISTANCE_SENSOR_DATA,
    PROPSONAR_STATUS_DATA,
};
use crate::{distance_sensor_from_estimate, DistanceSensorConfig};

/// A PROPSONAR_STATUS of a sensor an hour after boot, detecting a wall at 0.62 m.
pub fn status() -> PROPSONAR_STATUS_DATA {
    PROPSONAR_STATUS_DATA {
        uptime_ms: 3_600_123,
        sample_rate_hz: 48_000,
        estimate_rate_hz: 23.4,
        frame_len: 2048,
        method: PropsonarMethod::PROPSONAR_METHOD_BEAM,
        extraction: PropsonarExtraction::PROPSONAR_EXTRACTION_TRACKED,
        flags: PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DETECTED
            | PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DELAY_SERIES,
        delay_s: 0.003_51,
        distance_m: 0.6234,
        quality: 87,
        peak_sidelobe_db: 9.25,
        mic_level_dbfs: [-23.5, -24.75],
        clip_count: [3, 70_000],
        cpu_load: 415,
        dma_overruns: 2,
    }
}

/// The DISTANCE_SENSOR of the golden frame (tests/dialect/golden_frame.rs): default config,
/// t = 1234 ms, 0.6234 m, quality 87, variance 4e-4 m^2, detected.
pub fn distance_sensor() -> DISTANCE_SENSOR_DATA {
    distance_sensor_from_estimate(&DistanceSensorConfig::default(), 1234, 0.6234, 87, 4.0e-4, true)
}
