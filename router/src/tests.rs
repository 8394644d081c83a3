//! Routing-rule tests on the sans-IO core: literal frames, virtual time, no sockets.

use propsonar_time::{Duration, Instant};

use super::*;
use crate::mavframe::{frame_crc, MessageTable, MAX_FRAME_LEN};

const HEARTBEAT: u32 = 0;
const COMMAND_LONG: u32 = 76;
const DISTANCE_SENSOR: u32 = 132;
/// HEARTBEAT payload: custom_mode 0, type 2 (quadrotor), autopilot 3, base_mode 0, status 4, version 3.
const HEARTBEAT_PAYLOAD: [u8; 9] = [0, 0, 0, 0, 2, 3, 0, 4, 3];

fn table() -> &'static MessageTable {
    MessageTable::propsonar()
}

/// A MAVLink 2 frame from `sysid/compid` with checksum over the dialect's crc_extra.
fn frame_v2(seq: u8, sysid: u8, compid: u8, msg_id: u32, payload: &[u8]) -> Vec<u8> {
    let id = msg_id.to_le_bytes();
    let mut frame = vec![0xFD, payload.len() as u8, 0, 0, seq, sysid, compid, id[0], id[1], id[2]];
    frame.extend_from_slice(payload);
    let crc_extra = table().get(msg_id).map_or(0, |info| info.crc_extra);
    let crc = frame_crc(&frame[1..], crc_extra);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

fn heartbeat(seq: u8, sysid: u8, compid: u8) -> Vec<u8> {
    frame_v2(seq, sysid, compid, HEARTBEAT, &HEARTBEAT_PAYLOAD)
}

/// COMMAND_LONG from `sysid/compid` to `target`, the command number in the payload.
fn command(seq: u8, (sysid, compid): (u8, u8), target: (u8, u8), cmd: u16) -> Vec<u8> {
    let mut payload = vec![0u8; 33];
    payload[28..30].copy_from_slice(&cmd.to_le_bytes());
    payload[30] = target.0;
    payload[31] = target.1;
    frame_v2(seq, sysid, compid, COMMAND_LONG, &payload)
}

fn distance(seq: u8, sysid: u8, compid: u8, distance_cm: u16) -> Vec<u8> {
    let mut payload = vec![0u8; 14];
    payload[8..10].copy_from_slice(&distance_cm.to_le_bytes());
    frame_v2(seq, sysid, compid, DISTANCE_SENSOR, &payload)
}

fn link(name: &str) -> LinkOptions {
    LinkOptions { name: name.into(), ..LinkOptions::default() }
}

/// Core time `t` ms after the epoch.
fn ms(t: u64) -> Instant {
    Instant::from_millis(t)
}

/// Autopilot (1/1), ground station (255/190), sensor (1/158), each on its own link, each heard once.
struct Net {
    core: RouterCore,
    autopilot: LinkId,
    gcs: LinkId,
    sensor: LinkId,
}

fn net(options: RouterOptions) -> Net {
    net_with(options, link("gcs"))
}

/// [`net`] with the ground-station link's options given.
fn net_with(options: RouterOptions, gcs: LinkOptions) -> Net {
    let mut core = RouterCore::new(options, table());
    let autopilot = core.add_link(link("autopilot"));
    let gcs = core.add_link(gcs);
    let sensor = core.add_link(link("sensor"));
    core.handle_frame(ms(0), autopilot, &heartbeat(0, 1, 1));
    core.handle_frame(ms(1), gcs, &heartbeat(0, 255, 190));
    core.handle_frame(ms(2), sensor, &heartbeat(0, 1, 158));
    Net { core, autopilot, gcs, sensor }
}

fn forwarded(destinations: Vec<LinkId>) -> Decision {
    Decision { verdict: Verdict::Forwarded, destinations }
}

#[test]
fn broadcast_goes_everywhere_but_back() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    assert_eq!(
        core.handle_frame(ms(10), autopilot, &heartbeat(1, 1, 1)),
        forwarded(vec![gcs, sensor])
    );
    assert_eq!(
        core.handle_frame(ms(11), sensor, &distance(1, 1, 158, 123)),
        forwarded(vec![autopilot, gcs])
    );
    assert_eq!(core.links_of(255, 190), vec![gcs]);
}

#[test]
fn targeted_frames_go_only_where_the_target_was_heard() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    let gcs_id = (255, 190);
    assert_eq!(
        core.handle_frame(ms(10), gcs, &command(1, gcs_id, (1, 1), 400)),
        forwarded(vec![autopilot])
    );
    assert_eq!(
        core.handle_frame(ms(11), gcs, &command(2, gcs_id, (1, 158), 1)),
        forwarded(vec![sensor])
    );
    // target_component 0: every component of system 1.
    assert_eq!(
        core.handle_frame(ms(12), gcs, &command(3, gcs_id, (1, 0), 1)),
        forwarded(vec![autopilot, sensor])
    );
    // target_system 0: broadcast.
    assert_eq!(
        core.handle_frame(ms(13), gcs, &command(4, gcs_id, (0, 0), 1)),
        forwarded(vec![autopilot, sensor])
    );
    // A system or component never heard: dropped, counted.
    let unknown = core.handle_frame(ms(14), gcs, &command(5, gcs_id, (42, 1), 1));
    assert_eq!(unknown.verdict, Verdict::NoRoute);
    let unknown_comp = core.handle_frame(ms(15), gcs, &command(6, gcs_id, (1, 99), 1));
    assert_eq!(unknown_comp.verdict, Verdict::NoRoute);
    assert_eq!(core.counters(gcs).map(|c| c.rx_dropped), Some(2));
}

#[test]
fn target_on_the_incoming_link_is_not_sent_back() {
    let Net { mut core, autopilot, .. } = net(RouterOptions::default());
    // The autopilot talks to a component behind its own link (a gimbal 1/154 on the same serial bus).
    core.handle_frame(ms(5), autopilot, &heartbeat(1, 1, 154));
    assert_eq!(
        core.handle_frame(ms(10), autopilot, &command(2, (1, 1), (1, 154), 1)),
        forwarded(vec![])
    );
}

#[test]
fn two_links_seeing_one_system_make_no_loop_and_no_duplicate() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    // A second path to the autopilot (a telemetry radio next to the serial cable).
    let radio = core.add_link(link("radio"));
    core.handle_frame(ms(20), radio, &heartbeat(1, 1, 1));
    // The autopilot's frames arriving on one path never go out of the other (that would loop).
    assert_eq!(
        core.handle_frame(ms(30), autopilot, &heartbeat(2, 1, 1)),
        forwarded(vec![gcs, sensor])
    );
    assert_eq!(core.handle_frame(ms(31), radio, &heartbeat(2, 1, 1)), forwarded(vec![gcs, sensor]));
    // A command to the autopilot goes out once, on the path heard most recently.
    assert_eq!(
        core.handle_frame(ms(40), gcs, &command(1, (255, 190), (1, 1), 400)),
        forwarded(vec![radio])
    );
    core.handle_frame(ms(50), autopilot, &heartbeat(3, 1, 1));
    assert_eq!(
        core.handle_frame(ms(60), gcs, &command(2, (255, 190), (1, 1), 400)),
        forwarded(vec![autopilot])
    );
}

#[test]
fn dedup_window_drops_the_second_copy_only_within_the_window() {
    let options =
        RouterOptions { dedup_window: Duration::from_millis(100), ..RouterOptions::default() };
    let Net { mut core, autopilot, gcs, sensor } = net(options);
    let radio = core.add_link(link("radio"));
    let frame = distance(9, 1, 158, 250);
    assert_eq!(core.handle_frame(ms(200), sensor, &frame), forwarded(vec![autopilot, gcs, radio]));
    assert_eq!(core.handle_frame(ms(250), radio, &frame).verdict, Verdict::Duplicate);
    assert_eq!(core.handle_frame(ms(299), sensor, &frame).verdict, Verdict::Duplicate);
    // 100 ms after the first copy the bytes count as new (a sequence number wrapped).
    assert_eq!(core.handle_frame(ms(300), sensor, &frame).verdict, Verdict::Forwarded);
    // Different bytes (next sequence number) are never duplicates.
    assert_eq!(
        core.handle_frame(ms(301), sensor, &distance(10, 1, 158, 250)).verdict,
        Verdict::Forwarded
    );
}

#[test]
fn the_dedup_timer_is_due_when_the_oldest_frame_leaves_the_window() {
    let options =
        RouterOptions { dedup_window: Duration::from_millis(100), ..RouterOptions::default() };
    let Net { mut core, sensor, .. } = net(options);
    // `net` routed three heartbeats at 0..2 ms: the first one is forgotten at 100 ms.
    assert_eq!(core.poll_timeout(), Some(ms(100)));
    core.handle_timeout(ms(99));
    assert_eq!(core.poll_timeout(), Some(ms(100)), "nothing was due before 100 ms");
    core.handle_timeout(ms(102));
    assert_eq!(core.poll_timeout(), None, "all three heartbeats left the window");
    let frame = distance(9, 1, 158, 250);
    core.handle_frame(ms(200), sensor, &frame);
    core.handle_frame(ms(250), sensor, &distance(10, 1, 158, 250));
    assert_eq!(core.poll_timeout(), Some(ms(300)));
    core.handle_timeout(ms(300));
    assert_eq!(core.poll_timeout(), Some(ms(350)));
    // Forgotten by the timer, the first frame's bytes are new again before any other frame came.
    assert_eq!(core.handle_frame(ms(301), sensor, &frame).verdict, Verdict::Forwarded);
}

#[test]
fn without_dedup_identical_frames_pass() {
    let Net { mut core, sensor, .. } = net(RouterOptions::default());
    let frame = distance(9, 1, 158, 250);
    assert_eq!(core.handle_frame(ms(10), sensor, &frame).verdict, Verdict::Forwarded);
    assert_eq!(core.handle_frame(ms(11), sensor, &frame).verdict, Verdict::Forwarded);
    assert_eq!(core.poll_timeout(), None, "no dedup, no timer");
}

#[test]
fn local_component_frames_coming_back_are_loops() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    let local = core.add_link(LinkOptions {
        name: "heartbeat".into(),
        local: true,
        ..LinkOptions::default()
    });
    let own = heartbeat(7, 1, 191);
    assert_eq!(core.handle_frame(ms(10), local, &own), forwarded(vec![autopilot, gcs, sensor]));
    // Another router echoes it back on the gcs link.
    assert_eq!(core.handle_frame(ms(11), gcs, &own).verdict, Verdict::Loop);
    assert_eq!(core.links_of(1, 191), vec![local]);
}

#[test]
fn filters_by_message_id_system_and_component() {
    let mut core = RouterCore::new(RouterOptions::default(), table());
    let autopilot = core.add_link(link("autopilot"));
    // The ground station link takes no DISTANCE_SENSOR and nothing from component 158.
    let gcs = core.add_link(LinkOptions {
        name: "gcs".into(),
        filter_out: Filter { block_msg_ids: vec![DISTANCE_SENSOR], ..Filter::default() },
        ..LinkOptions::default()
    });
    let quiet_gcs = core.add_link(LinkOptions {
        name: "quiet".into(),
        filter_out: Filter { block_src_components: vec![158], ..Filter::default() },
        ..LinkOptions::default()
    });
    // The sensor link may only send DISTANCE_SENSOR and HEARTBEAT, and only as system 1.
    let sensor = core.add_link(LinkOptions {
        name: "sensor".into(),
        filter_in: Filter {
            allow_msg_ids: vec![HEARTBEAT, DISTANCE_SENSOR],
            allow_src_systems: vec![1],
            ..Filter::default()
        },
        ..LinkOptions::default()
    });
    assert_eq!(
        core.handle_frame(ms(1), sensor, &distance(0, 1, 158, 100)),
        forwarded(vec![autopilot])
    );
    assert_eq!(
        core.handle_frame(ms(2), sensor, &heartbeat(1, 1, 158)),
        forwarded(vec![autopilot, gcs])
    );
    assert_eq!(
        core.handle_frame(ms(3), sensor, &command(2, (1, 158), (0, 0), 1)).verdict,
        Verdict::Filtered
    );
    assert_eq!(core.handle_frame(ms(4), sensor, &heartbeat(3, 2, 158)).verdict, Verdict::Filtered);
    assert_eq!(
        core.handle_frame(ms(5), autopilot, &heartbeat(0, 1, 1)),
        forwarded(vec![gcs, quiet_gcs, sensor])
    );
    assert_eq!(core.counters(sensor).map(|c| c.rx_dropped), Some(2));
}

#[test]
fn unknown_ids_are_broadcast_unchecked_and_teach_nothing() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    // A vendor message 42000 from a new system 7/1.
    let vendor = frame_v2(0, 7, 1, 42_000, &[1, 2, 3]);
    assert_eq!(core.handle_frame(ms(10), autopilot, &vendor), forwarded(vec![gcs, sensor]));
    assert!(core.links_of(7, 1).is_empty());
    assert_eq!(core.counters(autopilot).map(|c| c.unchecked), Some(1));

    let strict = RouterOptions { forward_unknown: false, ..RouterOptions::default() };
    let Net { mut core, autopilot, .. } = net(strict);
    assert_eq!(core.handle_frame(ms(10), autopilot, &vendor).verdict, Verdict::Unknown);
}

#[test]
fn invalid_frames_are_counted_not_routed() {
    let Net { mut core, gcs, .. } = net(RouterOptions::default());
    let mut bad = heartbeat(1, 255, 190);
    bad[12] ^= 1;
    let decision = core.handle_frame(ms(10), gcs, &bad);
    assert!(matches!(decision.verdict, Verdict::Invalid(_)), "{decision:?}");
    assert_eq!(core.counters(gcs).map(|c| c.bad_crc), Some(1));
}

#[test]
fn down_links_count_drops_and_removed_links_forget_their_systems() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    core.set_link_up(gcs, false);
    assert_eq!(core.handle_frame(ms(10), autopilot, &heartbeat(1, 1, 1)), forwarded(vec![sensor]));
    assert_eq!(core.counters(gcs).map(|c| c.tx_dropped), Some(1));
    assert!(core.status_line().contains("gcs (down)"), "{}", core.status_line());
    core.set_link_up(gcs, true);
    core.remove_link(sensor);
    assert_eq!(
        core.handle_frame(ms(20), gcs, &command(1, (255, 190), (1, 158), 1)).verdict,
        Verdict::NoRoute
    );
    assert_eq!(core.handle_frame(ms(21), autopilot, &heartbeat(2, 1, 1)), forwarded(vec![gcs]));
}

#[test]
fn byte_streams_of_several_links_interleave_in_pieces() {
    let Net { mut core, autopilot, gcs, sensor } = net(RouterOptions::default());
    let from_sensor = [distance(1, 1, 158, 100), distance(2, 1, 158, 101)].concat();
    let from_gcs = command(1, (255, 190), (1, 1), 400);
    // Three-byte pieces, alternating between the two links, with one byte of noise on the gcs link.
    let mut noisy_gcs = vec![0x00];
    noisy_gcs.extend_from_slice(&from_gcs);
    let (mut a, mut b) = (from_sensor.chunks(3), noisy_gcs.chunks(3));
    loop {
        let (x, y) = (a.next(), b.next());
        if x.is_none() && y.is_none() {
            break;
        }
        if let Some(piece) = x {
            core.handle_bytes(ms(10), sensor, piece, false);
        }
        if let Some(piece) = y {
            core.handle_bytes(ms(10), gcs, piece, false);
        }
    }
    let mut out = Vec::new();
    while let Some(t) = core.poll_transmit() {
        out.push((t.from, t.frame.to_vec(), t.destinations));
    }
    let mut sensor_frames: Vec<_> = out.iter().filter(|o| o.0 == sensor).collect();
    assert_eq!(sensor_frames.len(), 2);
    assert_eq!(sensor_frames.remove(0).1, distance(1, 1, 158, 100));
    let gcs_frames: Vec<_> = out.iter().filter(|o| o.0 == gcs).collect();
    assert_eq!(gcs_frames.len(), 1);
    assert_eq!((&gcs_frames[0].1, &gcs_frames[0].2), (&from_gcs, &vec![autopilot]));
    let counters = core.counters(gcs).expect("gcs link");
    assert_eq!((counters.rx_frames, counters.garbage_bytes), (2, 1));
    assert_eq!(core.counters(autopilot).map(|c| c.tx_frames), Some(5));
}

#[test]
fn status_line_names_every_link_with_its_counters() {
    let Net { mut core, autopilot, .. } = net(RouterOptions::default());
    core.handle_frame(ms(10), autopilot, &heartbeat(1, 1, 1));
    let line = core.status_line();
    for name in ["autopilot: rx 2 (42 B) tx 2", "gcs: rx 1", "sensor: rx 1"] {
        assert!(line.contains(name), "{line}");
    }
}

mod trust_signing;
/// Bytes of 0xFE in the burst of the flood tests (issue 12: 16 KB froze every link for ~48 s).
const FLOOD_LEN: usize = 16 * 1024;
/// Scanner steps per byte of 0xFE at most: a look at the byte and at its (impossible) header.
const FLOOD_STEPS_PER_BYTE: u64 = 3;

#[test]
fn a_16_kb_burst_of_0xfe_on_one_link_leaves_the_others_unaffected() {
    use propsonar_dialect::scanner::MAX_STEPS_PER_BYTE;
    let Net { mut core, autopilot, gcs, .. } = net(RouterOptions::default());
    let noisy = core.add_link(link("noisy"));
    while core.poll_transmit().is_some() {}
    // The burst arrives on a stream in socket-read pieces, then the GCS talks.
    for piece in vec![0xFE; FLOOD_LEN].chunks(4096) {
        core.handle_bytes(ms(20), noisy, piece, false);
    }
    assert!(core.poll_transmit().is_none(), "noise made up a frame");
    let steps = core.scan_steps(noisy).expect("noisy link");
    assert!(
        steps <= MAX_STEPS_PER_BYTE * FLOOD_LEN as u64,
        "{steps} scanner steps for {FLOOD_LEN} bytes: not linear"
    );
    // The work, not the clock: every candidate is rejected by its header (no checksum), a few
    // steps per byte; at even 100 ns a step the burst costs ~5 ms of one core, under issue 12's
    // 10 ms for the other links' frames (the UDP test in link::tests checks they get through).
    assert!(
        steps <= FLOOD_STEPS_PER_BYTE * FLOOD_LEN as u64,
        "{steps} scanner steps for {FLOOD_LEN} bytes of 0xFE: more than {FLOOD_STEPS_PER_BYTE}/byte"
    );
    let beat = heartbeat(1, 255, 190);
    core.handle_bytes(ms(21), gcs, &beat, true);
    let transmit = core.poll_transmit().expect("the GCS heartbeat is routed");
    assert_eq!(transmit.frame.to_vec(), beat);
    assert!(transmit.destinations.contains(&autopilot) && transmit.destinations.contains(&noisy));
    let arm = command(2, (255, 190), (1, 1), 400);
    core.handle_bytes(ms(22), gcs, &arm, true);
    assert_eq!(core.poll_transmit().map(|t| t.destinations), Some(vec![autopilot]));
    // The noisy link's pending candidate costs it, not the others; its bytes count as garbage
    // (all but the tail of at most one frame still waiting for bytes).
    let noisy_counters = core.counters(noisy).expect("noisy link");
    assert!(noisy_counters.garbage_bytes >= (FLOOD_LEN - MAX_FRAME_LEN) as u64);
    assert_eq!(core.counters(gcs).map(|c| (c.rx_frames, c.garbage_bytes)), Some((3, 0)));
}
