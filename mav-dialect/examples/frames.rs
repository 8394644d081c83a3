//! Peer-test helper: `frames encode OUT.bin` writes a fixed set of frames built with this crate to
//! OUT.bin and prints each message as a JSON line; `frames decode < IN.bin` decodes a byte stream
//! with this crate's decoder and prints one JSON line per message or error, then the counters.
//! tests/peers/test_dialect.py checks both directions against pymavlink (mavgen from the same XML).
//! `frames sign KEY_HEX LINK_ID TIMESTAMP < IN.bin > OUT.bin` signs every MAVLink 2 frame (timestamps
//! counting up from TIMESTAMP); `frames verify KEY_HEX CLOCK < IN.bin` verifies each signed frame at
//! local clock CLOCK (10 us units since 2015) and prints one JSON line per frame
//! (tests/peers/test_signing.py, against pymavlink's signing).

use std::fmt::Write as _;
use std::io::{Read, Write};
use std::process::ExitCode;

use propsonar_dialect::delay_series::{DelaySeriesLayout, DelaySeriesSlices};
use propsonar_dialect::propsonar::MavState;
use propsonar_dialect::samples;
use propsonar_dialect::signing::{Signer, SigningKey, Verifier};
use propsonar_dialect::{
    distance_sensor_from_estimate, encode, obstacle_distance_from_wall, oriented_distance_sensor,
    sensor_heartbeat, Decoder, DistanceSensorConfig, MavHeader, MavMessage, MavlinkVersion,
    MeasuredWall, Message, OrientationPolicy, SectorLayout, MAX_FRAME_LEN,
};

/// Sender ids of the encoded frames (vehicle sysid 1, MAV_COMP_ID_PERIPHERAL).
const SYSTEM_ID: u32 = 1;
const COMPONENT_ID: u8 = 158;
/// Streams the `verify` mode remembers (more than any test stream has).
const VERIFY_STREAMS: usize = 16;
/// Exit code for bad arguments or input (the project's CLI convention).
const EXIT_BAD_INPUT: u8 = 2;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["encode", path] => encode_frames(path),
        ["decode"] => decode_stdin(),
        ["sign", key, link_id, timestamp] => match sign_args(key, link_id, timestamp) {
            Ok((key, link_id, timestamp)) => sign_stdin(key, link_id, timestamp),
            Err(error) => return bad_input(&error),
        },
        ["verify", key, clock] => match verify_args(key, clock) {
            Ok((key, clock)) => verify_stdin(key, clock),
            Err(error) => return bad_input(&error),
        },
        _ => {
            return bad_input(
                "usage: frames encode OUT.bin | frames decode < IN.bin | \
                 frames sign KEY_HEX LINK_ID TIMESTAMP < IN.bin | frames verify KEY_HEX CLOCK < IN.bin",
            );
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("frames: {error}");
            ExitCode::FAILURE
        }
    }
}

fn bad_input(message: &str) -> ExitCode {
    eprintln!("frames: {message}");
    ExitCode::from(EXIT_BAD_INPUT)
}

fn parse_key(hex: &str) -> Result<SigningKey, String> {
    SigningKey::from_hex(hex.as_bytes()).map_err(|e| format!("bad key: {e}"))
}

fn parse_number<T: std::str::FromStr>(text: &str, what: &str) -> Result<T, String> {
    text.parse().map_err(|_| format!("bad {what} `{text}`"))
}

fn sign_args(key: &str, link_id: &str, timestamp: &str) -> Result<(SigningKey, u8, u64), String> {
    Ok((parse_key(key)?, parse_number(link_id, "link id")?, parse_number(timestamp, "timestamp")?))
}

fn verify_args(key: &str, clock: &str) -> Result<(SigningKey, u64), String> {
    Ok((parse_key(key)?, parse_number(clock, "clock")?))
}

fn read_stdin() -> Result<Vec<u8>, String> {
    let mut input = Vec::new();
    std::io::stdin().read_to_end(&mut input).map_err(|e| format!("cannot read stdin: {e}"))?;
    Ok(input)
}

/// Cuts a clean stream of MAVLink 2 frames (no garbage: these are test files) into frames.
fn split_v2(mut input: &[u8]) -> Result<Vec<&[u8]>, String> {
    const HEADER_LEN: usize = 10;
    const CRC_LEN: usize = 2;
    const SIGNATURE_LEN: usize = 13;
    let mut frames = Vec::new();
    while !input.is_empty() {
        let at = frames.len();
        let (Some(0xFD), Some(&payload_len), Some(&flags)) =
            (input.first(), input.get(1), input.get(2))
        else {
            return Err(format!("frame {at}: not a MAVLink 2 frame"));
        };
        let signature = if flags & 1 != 0 { SIGNATURE_LEN } else { 0 };
        let len = HEADER_LEN + usize::from(payload_len) + CRC_LEN + signature;
        let frame = input.get(..len).ok_or(format!("frame {at}: truncated"))?;
        frames.push(frame);
        input = &input[len..];
    }
    Ok(frames)
}

fn sign_stdin(key: SigningKey, link_id: u8, timestamp: u64) -> Result<(), String> {
    let input = read_stdin()?;
    let mut signer = Signer::new(key, link_id);
    let mut out = Vec::new();
    for (at, frame) in split_v2(&input)?.into_iter().enumerate() {
        let msg_id = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
        let mut buf = [0u8; MAX_FRAME_LEN];
        buf[..frame.len()].copy_from_slice(frame);
        let len = signer
            .sign(&mut buf, frame.len(), MavMessage::extra_crc(msg_id), timestamp)
            .map_err(|e| format!("frame {at}: {e}"))?;
        out.extend_from_slice(&buf[..len]);
    }
    std::io::stdout().lock().write_all(&out).map_err(|e| e.to_string())
}

fn verify_stdin(key: SigningKey, clock: u64) -> Result<(), String> {
    let input = read_stdin()?;
    let mut verifier = Verifier::<VERIFY_STREAMS>::new(key);
    let mut stdout = std::io::stdout().lock();
    for frame in split_v2(&input)? {
        let (seq, sysid, compid) = (frame[4], frame[5], frame[6]);
        let line = match verifier.verify(frame, clock) {
            Ok(block) => format!(
                "{{\"ok\":true,\"seq\":{seq},\"sysid\":{sysid},\"compid\":{compid},\"link_id\":{},\"timestamp\":{}}}",
                block.link_id, block.timestamp
            ),
            Err(error) => format!("{{\"ok\":false,\"seq\":{seq},\"error\":\"{error}\"}}"),
        };
        writeln!(stdout, "{line}").map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The messages `encode` writes, with the protocol version of each frame.
fn sample_messages() -> Vec<(MavlinkVersion, MavMessage)> {
    let heartbeat = sensor_heartbeat(MavState::MAV_STATE_ACTIVE);
    let right = DistanceSensorConfig {
        orientation: DistanceSensorConfig::ORIENTATION_RIGHT,
        id: 2,
        ..DistanceSensorConfig::default()
    };
    let status = samples::status();
    let wall = MeasuredWall {
        distance_m: 0.74,
        azimuth_rad: 23f32.to_radians(),
        elevation_rad: -5f32.to_radians(),
    };
    // A synthetic delay series with an echo peak near lag 170, sent as 300 elements in 3 slices.
    let series: Vec<f32> = (0..700)
        .map(|i| (i as f32 * 0.05).sin() * 0.1 + if i == 170 { 1.0 } else { 0.0 })
        .collect();
    let layout = DelaySeriesLayout::covering(14, 614, 300);
    let mut messages = vec![
        (MavlinkVersion::V2, MavMessage::HEARTBEAT(heartbeat.clone())),
        (MavlinkVersion::V1, MavMessage::HEARTBEAT(heartbeat)),
        (MavlinkVersion::V2, MavMessage::DISTANCE_SENSOR(samples::distance_sensor())),
        (
            MavlinkVersion::V2,
            MavMessage::DISTANCE_SENSOR(distance_sensor_from_estimate(
                &right, 1284, 1.0, 0, 0.0, false,
            )),
        ),
        (MavlinkVersion::V2, MavMessage::PROPSONAR_STATUS(status)),
        // An array's outputs: a wall 0.74 m away whose normal is 23 deg right, 5 deg down.
        (
            MavlinkVersion::V2,
            MavMessage::DISTANCE_SENSOR(oriented_distance_sensor(
                &DistanceSensorConfig::default(),
                1300,
                &wall,
                81,
                2.5e-5,
                true,
                OrientationPolicy::default(),
            )),
        ),
        (
            MavlinkVersion::V2,
            MavMessage::OBSTACLE_DISTANCE(obstacle_distance_from_wall(
                &DistanceSensorConfig::default(),
                &SectorLayout::default(),
                1_300_000,
                Some(&wall),
            )),
        ),
    ];
    messages.extend(
        DelaySeriesSlices::new(layout, &series, 41, 1300, 48_000)
            .map(|slice| (MavlinkVersion::V2, MavMessage::PROPSONAR_DELAY_SERIES(slice))),
    );
    messages
}

fn encode_frames(path: &str) -> Result<(), String> {
    let mut bytes = Vec::new();
    let mut stdout = std::io::stdout().lock();
    for (sequence, (version, message)) in sample_messages().into_iter().enumerate() {
        let header = MavHeader {
            system_id: SYSTEM_ID,
            component_id: COMPONENT_ID,
            sequence: sequence as u8,
        };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let len = encode(version, header, &message, &mut buf).map_err(|e| e.to_string())?;
        bytes.extend_from_slice(&buf[..len]);
        writeln!(stdout, "{}", frame_json(&header, version, false, &message))
            .map_err(|e| e.to_string())?;
    }
    std::fs::write(path, &bytes).map_err(|e| format!("cannot write {path}: {e}"))
}

fn decode_stdin() -> Result<(), String> {
    let mut input = Vec::new();
    std::io::stdin().read_to_end(&mut input).map_err(|e| format!("cannot read stdin: {e}"))?;
    let mut stdout = std::io::stdout().lock();
    let mut decoder = Decoder::<MavMessage>::new();
    let mut events: Vec<_> = decoder.feed(&input).collect();
    events.extend(decoder.flush());
    for event in events {
        let line = match event {
            Ok(frame) => frame_json(&frame.header, frame.version, frame.signed, &frame.message),
            Err(error) => format!("{{\"error\":\"{error}\"}}"),
        };
        writeln!(stdout, "{line}").map_err(|e| e.to_string())?;
    }
    let s = decoder.stats();
    writeln!(
        stdout,
        "{{\"stats\":{{\"frames\":{},\"bad_crc\":{},\"unknown_message\":{},\"skipped_bytes\":{}}}}}",
        s.frames, s.bad_crc, s.unknown_message, s.skipped_bytes
    )
    .map_err(|e| e.to_string())
}

/// One JSON object: header, version, message name and id, and the fields of the messages the
/// sensor sends (enums as their integer values, as pymavlink reports them).
fn frame_json(
    header: &MavHeader,
    version: MavlinkVersion,
    signed: bool,
    message: &MavMessage,
) -> String {
    let mut j = String::new();
    let v = if version == MavlinkVersion::V2 { 2 } else { 1 };
    let id = message.message_id();
    let _ = write!(
        j,
        "{{\"version\":{v},\"signed\":{signed},\"sysid\":{},\"compid\":{},\"seq\":{},\"msg_id\":{id},\"crc_extra\":{},\"name\":\"{}\",\"fields\":{{",
        header.system_id,
        header.component_id,
        header.sequence,
        MavMessage::extra_crc(id),
        message.message_name()
    );
    let fields: Vec<(&str, String)> = match message {
        MavMessage::HEARTBEAT(m) => vec![
            ("type", (m.mavtype as u32).to_string()),
            ("autopilot", (m.autopilot as u32).to_string()),
            ("base_mode", m.base_mode.bits().to_string()),
            ("custom_mode", m.custom_mode.to_string()),
            ("system_status", (m.system_status as u32).to_string()),
            ("mavlink_version", m.mavlink_version.to_string()),
        ],
        MavMessage::DISTANCE_SENSOR(m) => vec![
            ("time_boot_ms", m.time_boot_ms.to_string()),
            ("min_distance", m.min_distance.to_string()),
            ("max_distance", m.max_distance.to_string()),
            ("current_distance", m.current_distance.to_string()),
            ("type", (m.mavtype as u32).to_string()),
            ("id", m.id.to_string()),
            ("orientation", (m.orientation as u32).to_string()),
            ("covariance", m.covariance.to_string()),
            ("horizontal_fov", num(m.horizontal_fov)),
            ("vertical_fov", num(m.vertical_fov)),
            ("quaternion", nums(&m.quaternion)),
            ("signal_quality", m.signal_quality.to_string()),
        ],
        MavMessage::PROPSONAR_STATUS(m) => vec![
            ("uptime_ms", m.uptime_ms.to_string()),
            ("sample_rate_hz", m.sample_rate_hz.to_string()),
            ("estimate_rate_hz", num(m.estimate_rate_hz)),
            ("frame_len", m.frame_len.to_string()),
            ("method", (m.method as u32).to_string()),
            ("extraction", (m.extraction as u32).to_string()),
            ("flags", m.flags.bits().to_string()),
            ("delay_s", num(m.delay_s)),
            ("distance_m", num(m.distance_m)),
            ("quality", m.quality.to_string()),
            ("peak_sidelobe_db", num(m.peak_sidelobe_db)),
            ("mic_level_dbfs", nums(&m.mic_level_dbfs)),
            ("clip_count", list(&m.clip_count)),
            ("cpu_load", m.cpu_load.to_string()),
            ("dma_overruns", m.dma_overruns.to_string()),
        ],
        MavMessage::PROPSONAR_DELAY_SERIES(m) => vec![
            ("time_boot_ms", m.time_boot_ms.to_string()),
            ("sample_rate_hz", m.sample_rate_hz.to_string()),
            ("value_min", num(m.value_min)),
            ("value_max", num(m.value_max)),
            ("sequence", m.sequence.to_string()),
            ("first_lag", m.first_lag.to_string()),
            ("lag_step", m.lag_step.to_string()),
            ("total_len", m.total_len.to_string()),
            ("offset", m.offset.to_string()),
            ("count", m.count.to_string()),
            ("data", list(&m.data)),
        ],
        MavMessage::OBSTACLE_DISTANCE(m) => vec![
            ("time_usec", m.time_usec.to_string()),
            ("distances", list(&m.distances)),
            ("min_distance", m.min_distance.to_string()),
            ("max_distance", m.max_distance.to_string()),
            ("sensor_type", (m.sensor_type as u32).to_string()),
            ("increment", m.increment.to_string()),
            ("increment_f", num(m.increment_f)),
            ("angle_offset", num(m.angle_offset)),
            ("frame", (m.frame as u32).to_string()),
        ],
        _ => Vec::new(),
    };
    let body: Vec<String> = fields.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
    j.push_str(&body.join(","));
    j.push_str("}}");
    j
}

/// A JSON array of numbers.
fn list<T: ToString>(values: &[T]) -> String {
    let items: Vec<String> = values.iter().map(ToString::to_string).collect();
    format!("[{}]", items.join(","))
}

/// A JSON number for an f32 (shortest form that reads back as the same f32); null if not finite.
fn num(value: f32) -> String {
    if value.is_finite() {
        value.to_string()
    } else {
        "null".to_owned()
    }
}

/// A JSON array of f32 values.
fn nums(values: &[f32]) -> String {
    let items: Vec<String> = values.iter().map(|&v| num(v)).collect();
    format!("[{}]", items.join(","))
}
