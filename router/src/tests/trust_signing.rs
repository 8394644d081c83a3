//! Trust-rule and signing tests on the sans-IO core: impostors, command and sensor rules, per-link
//! signing. Literal frames from the parent module's helpers, virtual time.

use propsonar_dialect::signing::{sign_in_place, SigningKey, TIMESTAMP_UNITS_PER_S};

use super::*;
use crate::mavframe::Frame;
use crate::signing::{LinkSigning, SignatureDrop, SigningMode};
use crate::trust::{LinkTrust, Refusal, TrustOptions};

const STATUSTEXT: u32 = 253;
const MAV_CMD_COMPONENT_ARM_DISARM: u16 = 400;
const KEY: SigningKey = SigningKey::new([7; 32]);
/// Signing clock at core time zero: 2026-01-01 in 10 us units since 2015.
const CLOCK_AT_START: u64 = (11 * 365 + 3) * 86_400 * TIMESTAMP_UNITS_PER_S;

fn trusted() -> RouterOptions {
    RouterOptions {
        trust: TrustOptions::recommended(),
        signing_clock_at_start: CLOCK_AT_START,
        ..RouterOptions::default()
    }
}

fn ground_station(name: &str) -> LinkOptions {
    LinkOptions {
        name: name.into(),
        trust: LinkTrust { ground_station: true, ..LinkTrust::default() },
        ..LinkOptions::default()
    }
}

/// Autopilot 1/1, a ground-station link with QGC 255/190, the sensor 1/158, each heard once.
fn trusted_net() -> Net {
    net_with(trusted(), ground_station("gcs"))
}

/// Every transmit queued so far.
fn drain(core: &mut RouterCore) -> Vec<Transmit> {
    std::iter::from_fn(|| core.poll_transmit()).collect()
}

/// `frame` signed with `key` on link id 0 at `timestamp`.
fn signed(frame: &[u8], key: &SigningKey, timestamp: u64) -> Vec<u8> {
    let mut buf = [0u8; 280];
    buf[..frame.len()].copy_from_slice(frame);
    let msg_id = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
    let crc_extra = table().get(msg_id).map_or(0, |info| info.crc_extra);
    let len = sign_in_place(&mut buf, frame.len(), crc_extra, key, 0, timestamp).expect("signable");
    buf[..len].to_vec()
}

#[test]
fn an_impostor_heartbeating_as_the_autopilot_does_not_steal_its_route() {
    let Net { mut core, autopilot, gcs, .. } = trusted_net();
    let impostor = core.add_link(link("impostor"));
    let (mut to_autopilot, mut to_impostor) = (0, 0);
    for i in 0..30u8 {
        let t = 100 + u64::from(i) * 100;
        // The impostor heartbeats as 1/1 more often than the real autopilot (every 100 ms).
        core.handle_bytes(ms(t), impostor, &heartbeat(i, 1, 1), true);
        if i % 10 == 0 {
            core.handle_bytes(ms(t + 1), autopilot, &heartbeat(i, 1, 1), true);
        }
        let arm = command(i, (255, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
        core.handle_bytes(ms(t + 50), gcs, &arm, true);
        for transmit in drain(&mut core) {
            if transmit.from == gcs {
                to_autopilot += transmit.destinations.iter().filter(|&&l| l == autopilot).count();
                to_impostor += transmit.destinations.iter().filter(|&&l| l == impostor).count();
            }
        }
    }
    assert_eq!((to_autopilot, to_impostor), (30, 0));
    assert_eq!(core.links_of(1, 1), vec![autopilot]);
    assert_eq!(core.pinned_link((1, 1)), Some(autopilot));
    let counters = core.counters(impostor).expect("impostor link");
    // All 30 of its frames dropped; all it got were the autopilot's 3 broadcast heartbeats.
    assert_eq!((counters.impostor, counters.rx_dropped, counters.tx_frames), (30, 30, 3));
    // Its frames are not forwarded either: the ground station never sees the fake autopilot.
    assert_eq!(
        core.handle_frame(ms(5000), impostor, &heartbeat(99, 1, 1)).verdict,
        Verdict::Untrusted(Refusal::Impostor { pinned: autopilot })
    );
}

/// `count` rounds `period_ms` apart from 0.1 s, the autopilot heartbeating once a second; `send`
/// feeds a round's frames (round, time in ms). Returns the router's own STATUSTEXTs and the rest.
fn rounds(
    core: &mut RouterCore,
    autopilot: LinkId,
    period_ms: u64,
    count: u64,
    mut send: impl FnMut(&mut RouterCore, u64, u64),
) -> (Vec<Transmit>, Vec<Transmit>) {
    let (mut alerts, mut others) = (Vec::new(), Vec::new());
    for i in 0..count {
        let t = 100 + i * period_ms;
        if (i * period_ms) % 1000 == 0 {
            core.handle_bytes(ms(t), autopilot, &heartbeat(0, 1, 1), true);
        }
        send(core, i, t);
        let (own, rest): (Vec<_>, Vec<_>) =
            drain(core).into_iter().partition(|t| t.from == ROUTER_ITSELF);
        alerts.extend(own);
        others.extend(rest);
    }
    (alerts, others)
}

#[test]
fn an_impostor_is_reported_to_ground_stations_once_per_warn_interval() {
    let Net { mut core, autopilot, gcs, sensor } = trusted_net();
    let impostor = core.add_link(link("impostor"));
    // 25 s of impostor heartbeats at 10 Hz while the autopilot keeps talking.
    let (alerts, _) = rounds(&mut core, autopilot, 100, 250, |core, _, t| {
        core.handle_bytes(ms(t + 1), impostor, &heartbeat(0, 1, 1), true);
    });
    // Warnings at 0.1 s, 10.1 s and 20.1 s only (10 s apart), each to the ground-station link.
    assert_eq!(alerts.len(), 3);
    for alert in &alerts {
        assert_eq!(alert.destinations, vec![gcs]);
        assert!(!alert.destinations.contains(&sensor));
        let frame = Frame::parse(&alert.frame, table()).expect("valid STATUSTEXT");
        let header = frame.header();
        assert_eq!((header.msg_id, header.sysid, header.compid), (STATUSTEXT, 1, 191));
        // severity 4 (WARNING), then the text.
        assert_eq!(frame.payload()[0], 4);
        let text = String::from_utf8_lossy(&frame.payload()[1..]);
        assert!(text.starts_with("impostor 1/1 on impostor"), "{text}");
    }
    assert_eq!(core.counters(impostor).map(|c| c.impostor), Some(250));
    assert!(core.status_line().contains("impostor 250"), "{}", core.status_line());
}

#[test]
fn a_route_moves_only_after_its_link_was_silent_for_the_takeover_time() {
    let Net { mut core, autopilot, gcs, .. } = trusted_net();
    let radio = core.add_link(link("radio"));
    let arm = |seq| command(seq, (255, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    // 4.9 s after the autopilot was last heard: still pinned.
    assert!(matches!(
        core.handle_frame(ms(4_900), radio, &heartbeat(1, 1, 1)).verdict,
        Verdict::Untrusted(Refusal::Impostor { .. })
    ));
    assert_eq!(core.handle_frame(ms(4_950), gcs, &arm(1)), forwarded(vec![autopilot]));
    // 5 s of silence: the radio takes the route, and the old link is now the one refused.
    assert_eq!(
        core.handle_frame(ms(5_000), radio, &heartbeat(2, 1, 1)).verdict,
        Verdict::Forwarded
    );
    assert_eq!(core.pinned_link((1, 1)), Some(radio));
    assert_eq!(core.handle_frame(ms(5_010), gcs, &arm(2)), forwarded(vec![radio]));
    assert!(matches!(
        core.handle_frame(ms(5_020), autopilot, &heartbeat(3, 1, 1)).verdict,
        Verdict::Untrusted(Refusal::Impostor { .. })
    ));
    // A removed link loses its pins at once.
    core.remove_link(radio);
    assert_eq!(
        core.handle_frame(ms(5_030), autopilot, &heartbeat(4, 1, 1)).verdict,
        Verdict::Forwarded
    );
}

#[test]
fn a_ground_station_link_commands_only_from_its_configured_sysids() {
    let Net { mut core, autopilot, gcs, .. } = trusted_net();
    // An ARM from an unknown sysid (42) on the ground-station link never reaches the autopilot.
    let rogue_arm = command(1, (42, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    let decision = core.handle_frame(ms(10), gcs, &rogue_arm);
    assert_eq!(decision.verdict, Verdict::Untrusted(Refusal::CommandNotAllowed));
    assert!(decision.destinations.is_empty());
    assert_eq!(core.counters(gcs).map(|c| c.not_permitted), Some(1));
    // Its heartbeat still passes (only commands and setpoints are restricted) ...
    assert_eq!(core.handle_frame(ms(11), gcs, &heartbeat(0, 42, 190)).verdict, Verdict::Forwarded);
    // ... and QGC's 255 may command.
    let arm = command(2, (255, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(core.handle_frame(ms(12), gcs, &arm), forwarded(vec![autopilot]));
    // A link configured for sysid 42 only: 42 may, 255 may not.
    let other = core.add_link(LinkOptions {
        name: "other-gcs".into(),
        trust: LinkTrust { ground_station: true, command_sysids: vec![42] },
        ..LinkOptions::default()
    });
    let from_42 = command(3, (42, 191), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(core.handle_frame(ms(13), other, &from_42).destinations, vec![autopilot]);
    let from_255 = command(4, (255, 191), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(
        core.handle_frame(ms(14), other, &from_255).verdict,
        Verdict::Untrusted(Refusal::CommandNotAllowed)
    );
}

/// The text of a router STATUSTEXT (severity WARNING).
fn alert_text(alert: &Transmit) -> String {
    let frame = Frame::parse(&alert.frame, table()).expect("valid STATUSTEXT");
    let header = frame.header();
    assert_eq!((header.msg_id, header.sysid, header.compid), (STATUSTEXT, 1, 191));
    assert_eq!(frame.payload()[0], 4, "severity WARNING");
    String::from_utf8_lossy(&frame.payload()[1..]).trim_end_matches('\0').to_string()
}

#[test]
fn a_flood_of_refused_commands_is_reported_once_per_warn_interval() {
    let Net { mut core, autopilot, gcs, .. } = trusted_net();
    let impostor = core.add_link(link("impostor"));
    // 25 s of rogue ARMs (sysid 42) at 100 Hz on the ground-station link; one impostor frame at
    // 12 s, while the refusals are being suppressed.
    let (alerts, others) = rounds(&mut core, autopilot, 10, 2500, |core, i, t| {
        let rogue_arm = command(i as u8, (42, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
        core.handle_bytes(ms(t + 1), gcs, &rogue_arm, true);
        if i == 1190 {
            core.handle_bytes(ms(t + 2), impostor, &heartbeat(0, 1, 1), true);
        }
    });
    assert!(others.iter().all(|t| t.from != gcs || !t.destinations.contains(&autopilot)));
    let texts: Vec<String> = alerts.iter().map(alert_text).collect();
    // Refusals warned at 0.1 s, 10.1 s and 20.1 s (the later two say how many were not), the
    // impostor at once: its own limit. Each to the ground-station link.
    assert_eq!(
        texts,
        [
            "refused COMMAND_LONG from 42/190 on gcs",
            "refused COMMAND_LONG from 42/190 on gcs (+999)",
            "impostor 1/1 on impostor",
            "refused COMMAND_LONG from 42/190 on gcs (+999)",
        ]
    );
    assert!(alerts.iter().all(|a| a.destinations == vec![gcs]));
    assert_eq!(core.counters(gcs).map(|c| c.not_permitted), Some(2500));
}

#[test]
fn a_refused_distance_sensor_report_is_reported_to_ground_stations() {
    let Net { mut core, gcs, .. } = trusted_net();
    let stranger = core.add_link(link("stranger"));
    core.handle_bytes(ms(10), stranger, &distance(0, 1, 42, 30), true);
    let alerts: Vec<Transmit> =
        drain(&mut core).into_iter().filter(|t| t.from == ROUTER_ITSELF).collect();
    assert_eq!(alerts.len(), 1);
    assert_eq!(alert_text(&alerts[0]), "refused DISTANCE_SENSOR from 1/42 on stranger");
    assert_eq!(alerts[0].destinations, vec![gcs]);
}

#[test]
fn only_the_configured_sensor_may_send_distance_sensor() {
    let Net { mut core, autopilot, gcs, sensor } = trusted_net();
    let stranger = core.add_link(link("stranger"));
    assert_eq!(
        core.handle_frame(ms(10), stranger, &distance(0, 1, 42, 30)).verdict,
        Verdict::Untrusted(Refusal::SensorNotAllowed)
    );
    assert_eq!(
        core.handle_frame(ms(11), sensor, &distance(1, 1, 158, 30)),
        forwarded(vec![autopilot, gcs, stranger])
    );
    // Trust off (RouterOptions::default): anyone may, as before.
    let Net { mut core, sensor, .. } = net(RouterOptions::default());
    assert_eq!(
        core.handle_frame(ms(10), sensor, &distance(0, 1, 42, 30)).verdict,
        Verdict::Forwarded
    );
}

/// The autopilot (heard) and a ground-station link that signs with `mode`, link id 3.
fn signing_net(mode: SigningMode) -> (RouterCore, LinkId, LinkId) {
    let mut core = RouterCore::new(trusted(), table());
    let autopilot = core.add_link(link("autopilot"));
    let signing = Some(LinkSigning { key: KEY, mode, link_id: 3 });
    let gcs = core.add_link(LinkOptions { signing, ..ground_station("gcs") });
    core.handle_frame(ms(0), autopilot, &heartbeat(0, 1, 1));
    (core, autopilot, gcs)
}

#[test]
fn a_required_link_drops_unsigned_forged_and_replayed_frames() {
    let (mut core, autopilot, gcs) = signing_net(SigningMode::Require);
    let now = CLOCK_AT_START;
    let arm = |seq| command(seq, (255, 190), (1, 1), MAV_CMD_COMPONENT_ARM_DISARM);
    // Unsigned: dropped, counted.
    assert_eq!(
        core.handle_frame(ms(10), gcs, &arm(0)).verdict,
        Verdict::Signature(SignatureDrop::Unsigned)
    );
    // Signed with another key, or with a flipped signature byte: forged.
    let other_key = signed(&arm(1), &SigningKey::new([8; 32]), now);
    let mut flipped = signed(&arm(1), &KEY, now);
    let last = flipped.len() - 1;
    flipped[last] ^= 1;
    for forged in [other_key, flipped] {
        let decision = core.handle_frame(ms(20), gcs, &forged);
        assert_eq!(decision.verdict, Verdict::Signature(SignatureDrop::BadSignature));
        assert!(decision.destinations.is_empty());
    }
    // Signed right: forwarded byte for byte (never re-signed); the same bytes again: a replay.
    let good = signed(&arm(2), &KEY, now + 1);
    core.handle_bytes(ms(30), gcs, &good, true);
    let sent = drain(&mut core);
    assert_eq!(sent.len(), 1);
    assert_eq!((sent[0].verdict, &sent[0].destinations), (Verdict::Forwarded, &vec![autopilot]));
    assert_eq!(sent[0].frame_for(autopilot), &good[..]);
    assert_eq!(
        core.handle_frame(ms(40), gcs, &good).verdict,
        Verdict::Signature(SignatureDrop::Replayed)
    );
    // A new stream signed two minutes in the past: stale, a replay too.
    let old = signed(&heartbeat(0, 255, 191), &KEY, now - 120 * TIMESTAMP_UNITS_PER_S);
    assert_eq!(
        core.handle_frame(ms(50), gcs, &old).verdict,
        Verdict::Signature(SignatureDrop::Replayed)
    );
    let c = core.counters(gcs).expect("gcs link");
    assert_eq!((c.unsigned_dropped, c.bad_signature, c.replayed, c.rx_dropped), (1, 2, 2, 5));
    // Forged frames taught the table nothing: 255/190 was heard only through the good frame.
    assert_eq!(core.links_of(255, 190), vec![gcs]);
    assert!(core.links_of(255, 191).is_empty());
}

#[test]
fn own_frames_are_signed_where_the_link_signs_and_forwarded_frames_never_are() {
    let (mut core, plain, signing_gcs) = signing_net(SigningMode::SignOutgoing);
    let local = core.add_link(LinkOptions {
        name: "heartbeat".into(),
        local: true,
        ..LinkOptions::default()
    });
    let own = heartbeat(5, 1, 191);
    let mut last_timestamp = 0;
    for step in 0..3u64 {
        core.handle_bytes(ms(1000 * step), local, &own, true);
        let sent = drain(&mut core);
        assert_eq!(sent.len(), 1);
        let t = &sent[0];
        assert_eq!(t.destinations, vec![plain, signing_gcs]);
        assert_eq!(t.frame_for(plain), &own[..], "unsigned to the plain link");
        let copy = t.frame_for(signing_gcs);
        assert_eq!(copy.len(), own.len() + 13);
        let mut verifier = propsonar_dialect::signing::Verifier::<4>::new(KEY);
        let block = verifier.verify(copy, CLOCK_AT_START).expect("signed with the link's key");
        assert_eq!(block.link_id, 3);
        // Timestamps follow the core clock: 100000 units per second.
        assert_eq!(block.timestamp, CLOCK_AT_START + step * TIMESTAMP_UNITS_PER_S);
        assert!(block.timestamp > last_timestamp);
        last_timestamp = block.timestamp;
        // Same header and payload apart from the SIGNED flag (and so the CRC).
        assert_eq!(copy[2], 1);
        assert_eq!(copy[3..19], own[3..19]);
    }
    // A frame from the autopilot is forwarded to the signing link exactly as received.
    core.handle_bytes(ms(5000), plain, &heartbeat(1, 1, 1), true);
    let sent = drain(&mut core);
    assert_eq!(sent[0].frame_for(signing_gcs), &heartbeat(1, 1, 1)[..]);
    assert!(sent[0].signed.is_empty());
    let gcs_counters = core.counters(signing_gcs).expect("gcs");
    // The autopilot's two heartbeats as received, the companion's three signed.
    assert_eq!(gcs_counters.tx_frames, 5);
    assert_eq!(gcs_counters.tx_bytes, 2 * 21 + 3 * (21 + 13));
}

#[test]
fn sign_outgoing_accepts_unsigned_but_not_forged_frames() {
    let (mut core, autopilot, gcs) = signing_net(SigningMode::SignOutgoing);
    assert_eq!(core.handle_frame(ms(1), gcs, &heartbeat(0, 255, 190)), forwarded(vec![autopilot]));
    let mut forged = signed(&heartbeat(1, 255, 190), &KEY, CLOCK_AT_START);
    // A changed timestamp byte (after the CRC, so the CRC still holds): the signature fails.
    let timestamp_at = forged.len() - 8;
    forged[timestamp_at] ^= 1;
    assert_eq!(
        core.handle_frame(ms(2), gcs, &forged).verdict,
        Verdict::Signature(SignatureDrop::BadSignature)
    );
}
