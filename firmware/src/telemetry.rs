//! Outgoing messages built from the app's state: HEARTBEAT, PROPSONAR_RANGE and DISTANCE_SENSOR
//! (dialect builders),
//! PROPSONAR_STATUS, PROPSONAR_DELAY_SERIES (dialect slicer), PARAM_VALUE, COMMAND_ACK and
//! AUTOPILOT_VERSION. Pure functions: no queues, no time source.

use num_traits::FromPrimitive;
use propsonar_dialect::delay_series::{DelaySeriesLayout, DelaySeriesSlices};
use propsonar_dialect::distance_sensor::{distance_sensor_from_estimate, DistanceSensorConfig};
use propsonar_dialect::params::{ALL, PARAM_ENCODING};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavCmd, MavModeFlag, MavProtocolCapability, MavResult, MavSensorOrientation,
    MavState, MavType, PropsonarExtraction, PropsonarMethod, PropsonarStatusFlags,
    AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, HEARTBEAT_DATA, PARAM_VALUE_DATA,
    PROPSONAR_STATUS_DATA,
};
use propsonar_dialect::range::{propsonar_range_from_estimate, RangeEstimate};
use propsonar_dsp::{Estimate, Extraction, Method};
use propsonar_time::Instant;

use crate::app::FirmwareEstimator;
use crate::audio::FrameLevels;
use crate::params::{idx, Params, PARAM_COUNT};
use crate::wire::OutMessage;

/// HEARTBEAT.mavlink_version (MAVLink 2 sets it to 3).
const MAVLINK_VERSION: u8 = 3;
/// COMMAND_ACK.progress when not IN_PROGRESS (common.xml: 255 = unknown / not applicable).
pub const PROGRESS_NONE: u8 = u8::MAX;

pub fn method_code(m: Method) -> u8 {
    match m {
        Method::Beam => 0,
        Method::Channel => 1,
    }
}

pub fn distance_config(params: &Params) -> DistanceSensorConfig {
    DistanceSensorConfig {
        min_distance_m: params.get(idx::MIN_DIST),
        max_distance_m: params.get(idx::MAX_DIST),
        orientation: MavSensorOrientation::from_u8(params.get(idx::ORIENT) as u8)
            .unwrap_or(MavSensorOrientation::MAV_SENSOR_ROTATION_NONE),
        id: params.get(idx::SENSOR_ID) as u8,
        horizontal_fov_rad: 0.0,
        vertical_fov_rad: 0.0,
    }
}

/// DISTANCE_SENSOR for `est`, measured at `now` (`time_boot_ms` wraps as MAVLink's does).
pub fn distance_sensor(params: &Params, est: &Estimate, now: Instant) -> OutMessage {
    OutMessage::DISTANCE_SENSOR(distance_sensor_from_estimate(
        &distance_config(params),
        now.time_boot_ms(),
        est.distance_m,
        est.quality,
        est.variance_m2,
        est.detected,
    ))
}

/// Microphones of the board (front and rear).
const MIC_COUNT: u8 = 2;

/// PROPSONAR_RANGE for `est` (its full-resolution distance), sent just before its DISTANCE_SENSOR.
pub fn full_range(params: &Params, est: &Estimate, now: Instant) -> OutMessage {
    let estimate = RangeEstimate::new(
        (est.distance_m, est.delay_s, est.quality, est.variance_m2, est.detected),
        MIC_COUNT,
    );
    let time_usec = now.as_nanos() / 1000;
    OutMessage::PROPSONAR_RANGE(propsonar_range_from_estimate(
        &distance_config(params),
        time_usec,
        &estimate,
    ))
}

pub fn heartbeat(status: MavState) -> OutMessage {
    OutMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        // No MAV_TYPE names a rangefinder; GENERIC with MAV_AUTOPILOT_INVALID makes ground
        // stations treat the sensor as a component of the vehicle, not as a vehicle.
        mavtype: MavType::MAV_TYPE_GENERIC,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: status,
        mavlink_version: MAVLINK_VERSION,
    })
}

/// AUTOPILOT_VERSION (on MAV_CMD_REQUEST_MESSAGE): tells ground stations how INT32 parameters
/// are encoded (the dialect's choice) and that we speak MAVLink 2.
pub fn autopilot_version(version: (u8, u8, u8)) -> OutMessage {
    let (major, minor, patch) = version;
    OutMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2 | PARAM_ENCODING,
        // common.xml: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE (0 dev).
        flight_sw_version: u32::from(major) << 24 | u32::from(minor) << 16 | u32::from(patch) << 8,
        ..AUTOPILOT_VERSION_DATA::default()
    })
}

pub fn param_value(params: &Params, i: usize) -> Option<OutMessage> {
    let d = ALL.get(i)?;
    Some(OutMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: d.encode_value(params.get(i)),
        param_count: PARAM_COUNT as u16,
        param_index: i as u16,
        param_id: d.param_id().into(),
        param_type: d.kind.mav_param_type(),
    }))
}

pub fn command_ack(
    command: MavCmd,
    result: MavResult,
    progress: u8,
    target: (u8, u8),
) -> OutMessage {
    OutMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress,
        result_param2: 0,
        target_system: target.0,
        target_component: target.1,
    })
}

/// Everything PROPSONAR_STATUS reports.
#[derive(Debug)]
pub struct StatusInputs<'a> {
    pub now: Instant,
    pub sample_rate_hz: f32,
    pub estimate_rate_hz: f32,
    pub estimator: &'a FirmwareEstimator,
    pub last: Option<Estimate>,
    pub levels: FrameLevels,
    pub clip_total: [u32; 2],
    pub clipped: bool,
    pub calibrating: bool,
    pub streaming_series: bool,
    pub cpu_load_permille: u16,
    pub dma_overruns: u32,
}

pub fn status(s: &StatusInputs<'_>) -> OutMessage {
    let c = s.estimator.config();
    let last = s.last.unwrap_or_default();
    let mut flags = PropsonarStatusFlags::empty();
    flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DETECTED, last.detected);
    flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_CALIBRATED, s.estimator.has_baseline());
    flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_CALIBRATING, s.calibrating);
    flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_DELAY_SERIES, s.streaming_series);
    flags.set(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_CLIPPING, s.clipped);
    let psr = s.estimator.last_peak_to_sidelobe();
    OutMessage::PROPSONAR_STATUS(PROPSONAR_STATUS_DATA {
        uptime_ms: s.now.time_boot_ms(),
        sample_rate_hz: libm::roundf(s.sample_rate_hz) as u32,
        estimate_rate_hz: s.estimate_rate_hz,
        delay_s: last.delay_s,
        distance_m: last.distance_m,
        peak_sidelobe_db: if psr > 0.0 { 20.0 * libm::log10f(psr) } else { 0.0 },
        mic_level_dbfs: s.levels.rms_dbfs,
        clip_count: s.clip_total,
        dma_overruns: s.dma_overruns,
        frame_len: c.frame_len as u16,
        cpu_load: s.cpu_load_permille,
        method: match c.method {
            Method::Beam => PropsonarMethod::PROPSONAR_METHOD_BEAM,
            Method::Channel => PropsonarMethod::PROPSONAR_METHOD_CHANNEL,
        },
        extraction: match c.extraction {
            Extraction::Paper => PropsonarExtraction::PROPSONAR_EXTRACTION_PAPER,
            Extraction::Tracked => PropsonarExtraction::PROPSONAR_EXTRACTION_TRACKED,
        },
        flags,
        quality: last.quality,
    })
}

/// The delay series between the lags of PSN_MIN_DIST and PSN_MAX_DIST (geometry-aware), in at
/// most PSN_DS_LEN max-pooled elements, as PROPSONAR_DELAY_SERIES messages.
pub fn delay_series<'a>(
    params: &Params,
    estimator: &'a FirmwareEstimator,
    sample_rate_hz: f32,
    sequence: u16,
    now: Instant,
) -> DelaySeriesSlices<'a> {
    let series = estimator.delay_series();
    let g = estimator.geometry();
    let lag = |d: f32| g.echo_delay_s(d) * sample_rate_hz;
    let min_lag =
        (libm::floorf(lag(params.get(idx::MIN_DIST))).max(0.0) as usize).min(series.len());
    let max_lag = (libm::ceilf(lag(params.get(idx::MAX_DIST))) as usize + 1)
        .clamp(min_lag + 1, series.len().max(min_lag + 1));
    let layout = DelaySeriesLayout::covering(min_lag, max_lag, params.get(idx::DS_LEN) as usize);
    DelaySeriesSlices::new(
        layout,
        series,
        sequence,
        now.time_boot_ms(),
        libm::roundf(sample_rate_hz) as u32,
    )
}
