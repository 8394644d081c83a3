//! COMMAND_LONG: reboot, free-field calibration (progress, result, persistence, effect),
//! message intervals and requests, refusals.

use propsonar_dialect::params::{self as table, PARAM_ENCODING};
use propsonar_dialect::propsonar::{
    MavCmd, MavMessage, MavProtocolCapability, MavResult, COMMAND_LONG_DATA, PROPSONAR_STATUS_DATA,
};
use propsonar_dialect::MessageData;
use propsonar_firmware::Port;

use crate::only;
use crate::support::{Bench, Scene, GCS, SENSOR};

fn command(cmd: MavCmd, params: [f32; 7], target_component: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: SENSOR.0,
        target_component,
        command: cmd,
        confirmation: 0,
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
    })
}

fn acks(b: &mut Bench) -> Vec<(MavCmd, MavResult, u8)> {
    only!(b.take(Port::Telem), COMMAND_ACK)
        .into_iter()
        .map(|(_, a)| {
            assert_eq!((a.target_system, a.target_component), GCS, "ACK goes to the sender");
            (a.command, a.result, a.progress)
        })
        .collect()
}

const CAL: [f32; 7] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];

/// A bench calibrated in the free field (3.6 s of audio without a wall, noise seed `seed`).
fn calibrated(seed: u64) -> Bench {
    let mut b = Bench::new();
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, CAL, SENSOR.1));
    b.play(&mut Scene::render(3.6, None, 0.02, seed));
    assert!(b.app.has_calibration());
    b
}

#[test]
fn reboot_is_acked_and_waits_for_pending_parameters() {
    let mut b = Bench::new();
    b.send(
        Port::Telem,
        &MavMessage::PARAM_SET(propsonar_dialect::propsonar::PARAM_SET_DATA {
            target_system: SENSOR.0,
            target_component: SENSOR.1,
            param_id: table::param_id_bytes("PSN_SENSOR_ID").into(),
            param_value: 4.0,
            param_type: propsonar_dialect::propsonar::MavParamType::MAV_PARAM_TYPE_INT32,
        }),
    );
    b.send(
        Port::Telem,
        &command(
            MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            SENSOR.1,
        ),
    );
    assert_eq!(
        acks(&mut b),
        [(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, MavResult::MAV_RESULT_ACCEPTED, u8::MAX)]
    );
    // The changed parameter is written first (no debounce wait before a reboot).
    assert!(!b.app.take_reboot_request());
    let image = b.app.take_persist_request().expect("persist before reboot").to_vec();
    b.app.on_persisted(true);
    assert!(b.app.take_reboot_request());
    let mut after = Bench::with_stored(&image);
    assert_eq!(
        after.app.params().get(table::index_of("PSN_SENSOR_ID").expect("param") as usize),
        4.0
    );
    after.idle(10.0);
}

#[test]
fn a_reboot_meant_for_the_autopilot_is_not_ours() {
    let mut b = Bench::new();
    // Broadcast with param1 = 1 ("reboot autopilot"): not for a peripheral.
    b.send(
        Port::Telem,
        &command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0),
    );
    // Addressed to the autopilot's component.
    b.send(
        Port::Telem,
        &command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1),
    );
    assert!(acks(&mut b).is_empty());
    assert!(!b.app.take_reboot_request());
}

#[test]
fn free_field_calibration_reports_progress_is_used_and_persisted() {
    let mut b = Bench::new();
    b.play(&mut Scene::render(0.5, None, 0.02, 41));
    b.take(Port::Telem);
    assert!(!b.app.has_calibration());
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, CAL, SENSOR.1));
    // Free field (no wall): csd_frames + 2 frames to settle, 64 averaged = 74 frames = 3.4 s.
    b.play(&mut Scene::render(3.8, None, 0.02, 42));
    let got = acks(&mut b);
    let cmd = MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION;
    assert_eq!(got.first(), Some(&(cmd, MavResult::MAV_RESULT_IN_PROGRESS, 0)));
    let progress: Vec<u8> =
        got.iter().filter(|a| a.1 == MavResult::MAV_RESULT_IN_PROGRESS).map(|a| a.2).collect();
    assert!(
        progress.len() >= 5 && progress.windows(2).all(|w| w[1] > w[0]),
        "progress {progress:?}"
    );
    assert_eq!(got.last(), Some(&(cmd, MavResult::MAV_RESULT_ACCEPTED, u8::MAX)));
    assert!(b.app.has_calibration());
    let cal_state = table::index_of("PSN_CAL_STATE").expect("param") as usize;
    assert_eq!(b.app.params().get(cal_state), 2.0);
    b.idle(600.0);
    let image = b.app.take_persist_request().expect("calibration persisted").to_vec();
    b.app.on_persisted(true);
    let after = Bench::with_stored(&image);
    assert!(after.app.has_calibration(), "calibration restored after a reboot");
    assert_eq!(after.app.params().get(cal_state), 2.0);
}

#[test]
fn calibration_removes_the_airframe_response_and_still_finds_the_wall() {
    // The free-field series of the airframe is subtracted: with a wall, the estimate still locks.
    let mut b = calibrated(43);
    b.take(Port::Telem);
    b.play(&mut Scene::render(2.0, Some(0.9), 0.02, 44));
    let ds = only!(b.take(Port::Telem), DISTANCE_SENSOR);
    let last = &ds.last().expect("estimates").1;
    assert!((last.current_distance as i32 - 90).abs() <= 2 && last.signal_quality > 1, "{last:?}");
}

#[test]
fn calibration_in_silence_fails() {
    let mut b = Bench::new();
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, CAL, SENSOR.1));
    b.play(&mut Scene::silence(1.0));
    let got = acks(&mut b);
    assert_eq!(got.last().map(|a| a.1), Some(MavResult::MAV_RESULT_FAILED));
    assert!(!b.app.has_calibration());
    let cal_state = table::index_of("PSN_CAL_STATE").expect("param") as usize;
    assert_eq!(b.app.params().get(cal_state), 3.0);
}

#[test]
fn a_failed_recalibration_drops_the_old_one_for_good() {
    let mut b = calibrated(46);
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, CAL, SENSOR.1));
    b.play(&mut Scene::silence(0.5));
    assert!(!b.app.has_calibration());
    b.idle(600.0);
    let image = b.app.take_persist_request().expect("record").to_vec();
    assert!(!Bench::with_stored(&image).app.has_calibration());
}

#[test]
fn refusals_unsupported_denied_and_silent() {
    let mut b = Bench::new();
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7], SENSOR.1));
    b.send(
        Port::Telem,
        &command(
            MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            SENSOR.1,
        ),
    );
    // A broadcast barometer calibration is the autopilot's business.
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, CAL, 0));
    b.send(Port::Telem, &command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7], 1));
    assert_eq!(
        acks(&mut b),
        [
            (MavCmd::MAV_CMD_NAV_TAKEOFF, MavResult::MAV_RESULT_UNSUPPORTED, u8::MAX),
            (MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, MavResult::MAV_RESULT_DENIED, u8::MAX),
        ]
    );
}

#[test]
fn message_interval_and_request_message() {
    let mut b = Bench::new();
    let status_id = PROPSONAR_STATUS_DATA::ID as f32;
    b.send(
        Port::Telem,
        &command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [status_id, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            SENSOR.1,
        ),
    );
    b.send(
        Port::Telem,
        &command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [132.0, 1e6 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            SENSOR.1,
        ),
    );
    b.send(
        Port::Telem,
        &command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], SENSOR.1),
    );
    b.send(
        Port::Telem,
        &command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [33.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], SENSOR.1),
    );
    let msgs = b.take(Port::Telem);
    let results: Vec<MavResult> = only!(msgs, COMMAND_ACK).iter().map(|(_, a)| a.result).collect();
    // Status off: accepted. DISTANCE_SENSOR at 5 Hz: below PSN_RATE_HZ's 10 Hz minimum, denied.
    // AUTOPILOT_VERSION: sent. GLOBAL_POSITION_INT (33): not a message the sensor has.
    assert_eq!(
        results,
        [
            MavResult::MAV_RESULT_ACCEPTED,
            MavResult::MAV_RESULT_DENIED,
            MavResult::MAV_RESULT_ACCEPTED,
            MavResult::MAV_RESULT_DENIED
        ]
    );
    let version = only!(msgs, AUTOPILOT_VERSION);
    assert_eq!(version.len(), 1);
    let caps = version[0].1.capabilities;
    assert!(
        caps.contains(PARAM_ENCODING)
            && caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2)
    );
    b.play(&mut Scene::render(2.5, Some(1.0), 0.02, 45));
    let msgs = b.take(Port::Telem);
    assert!(only!(msgs, PROPSONAR_STATUS).is_empty(), "status turned off");
    assert!(!only!(msgs, HEARTBEAT).is_empty(), "heartbeat always on");
}
