//! Hostile input: garbage, cut frames, bad CRCs, unknown messages, frames from ourselves, byte by
//! byte delivery. None of it may stop the sensor or change its state; valid frames in between
//! still count.

use propsonar_dialect::params as table;
use propsonar_dialect::propsonar::{
    MavMessage, MavParamType, HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};
use propsonar_dialect::{FrameWriter, MAX_FRAME_LEN};
use propsonar_firmware::Port;

use crate::only;
use crate::support::{Bench, Rng, Scene, SENSOR};

/// Seed printed with every failure (the garbage is reproducible).
const SEED: u64 = 0xF1A3_77E5;

fn read_max_dist() -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        target_system: SENSOR.0,
        target_component: SENSOR.1,
        param_id: table::param_id_bytes("PSN_MAX_DIST").into(),
        param_index: -1,
    })
}

#[test]
fn garbage_and_damaged_frames_are_ignored_and_valid_ones_between_them_answered() {
    let mut b = Bench::new();
    let mut rng = Rng::new(SEED);
    let valid = b.encode(&read_max_dist());
    let mut stream = Vec::new();
    for round in 0..50 {
        // Random bytes, often with start markers in them.
        for _ in 0..(rng.byte() as usize) {
            let x = rng.byte();
            stream.push(if x < 16 {
                0xFD
            } else if x < 24 {
                0xFE
            } else {
                x
            });
        }
        match round % 4 {
            0 => stream.extend_from_slice(&valid[..valid.len() / 2]), // cut short
            1 => {
                let mut bad = valid.clone();
                let i = 10 + (rng.byte() as usize) % (bad.len() - 12);
                bad[i] ^= 0x5A; // payload corrupted: CRC fails
                stream.extend_from_slice(&bad);
            }
            _ => {}
        }
        stream.extend_from_slice(&valid);
    }
    // Delivered in uneven pieces, some single bytes (partial reads).
    let mut at = 0;
    while at < stream.len() {
        let n = 1 + (rng.byte() as usize % 40);
        let end = (at + n).min(stream.len());
        b.receive(Port::Telem, &stream[at..end]);
        at = end;
    }
    let answers = only!(b.take(Port::Telem), PARAM_VALUE);
    assert_eq!(answers.len(), 50, "seed {SEED:#x}: every intact request answered once");
    let stats = b.app.decoder_stats(Port::Telem);
    assert!(
        stats.bad_crc + stats.unknown_message > 0,
        "seed {SEED:#x}: the damage was seen: {stats:?}"
    );
    // The sensor still streams afterwards.
    b.play(&mut Scene::render(0.5, Some(1.0), 0.02, 51));
    assert!(!only!(b.take(Port::Telem), DISTANCE_SENSOR).is_empty());
}

#[test]
fn random_bytes_never_change_anything() {
    let mut b = Bench::new();
    let mut rng = Rng::new(SEED ^ 1);
    let before = b.app.params().clone();
    for _ in 0..200 {
        let chunk: Vec<u8> = (0..(rng.byte() as usize + 1)).map(|_| rng.byte()).collect();
        b.receive(Port::Usb, &chunk);
    }
    assert_eq!(b.app.params(), &before, "seed {SEED:#x}");
    b.idle(600.0);
    assert!(b.app.take_persist_request().is_none(), "seed {SEED:#x}");
    assert!(!b.app.take_reboot_request());
}

#[test]
fn unknown_messages_and_our_own_echo_are_ignored() {
    let mut b = Bench::new();
    // A heartbeat of the autopilot: a message the sensor does not act on.
    b.send(Port::Telem, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    // A PARAM_SET that carries the sensor's own sysid/compid (our frame looped back).
    let mut own = FrameWriter::new(SENSOR.0, SENSOR.1);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let echo = own
        .write(
            &MavMessage::PARAM_SET(PARAM_SET_DATA {
                target_system: SENSOR.0,
                target_component: SENSOR.1,
                param_id: table::param_id_bytes("PSN_MAX_DIST").into(),
                param_value: 1.0,
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
            &mut buf,
        )
        .expect("encodes")
        .to_vec();
    b.receive(Port::Telem, &echo);
    assert!(only!(b.take(Port::Telem), PARAM_VALUE).is_empty());
    assert_eq!(b.app.params().get(table::index_of("PSN_MAX_DIST").expect("param") as usize), 2.0);
}
