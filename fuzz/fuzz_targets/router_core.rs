//! Fuzzes the router's sans-IO core with trust rules and signing on: a script of raw bytes and
//! forged frames (`propsonar_fuzz::Forge::script`) arriving on four links (a plain one, a ground
//! station, a local component, one that requires signatures); each piece's `meta` picks the link,
//! the end of a datagram and the time step. No panic; every frame it forwards parses; nothing
//! unsigned from the signing link and no refused command is forwarded; the router's own
//! STATUSTEXT warnings stay within their rate limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use propsonar_dialect::signing::SigningKey;
use propsonar_fuzz::Forge;
use propsonar_router::mavframe::{Frame, MessageTable};
use propsonar_router::signing::{LinkSigning, SigningMode};
use propsonar_router::trust::{LinkTrust, TrustOptions, COMMAND_MSG_IDS};
use propsonar_router::{LinkOptions, RouterCore, RouterOptions, Verdict, ROUTER_ITSELF};
use propsonar_time::{Duration, Instant};

/// Kinds of rate-limited router warnings (impostor, refused command or sensor report).
const WARNING_KINDS: u64 = 2;

fuzz_target!(|data: &[u8]| {
    let table = MessageTable::propsonar();
    let trust = TrustOptions::recommended();
    let warn_interval = trust.warn_interval;
    let options = RouterOptions {
        dedup_window: Duration::from_millis(100),
        trust,
        signing_clock_at_start: 1 << 40,
        ..RouterOptions::default()
    };
    let mut core = RouterCore::new(options, table);
    let link = |name: &str| LinkOptions { name: name.into(), ..LinkOptions::default() };
    let plain = core.add_link(link("plain"));
    let ground = core.add_link(LinkOptions {
        trust: LinkTrust { ground_station: true, ..LinkTrust::default() },
        ..link("gcs")
    });
    let local = core.add_link(LinkOptions { local: true, ..link("local") });
    let signed = core.add_link(LinkOptions {
        signing: Some(LinkSigning {
            key: SigningKey::from_file_bytes(&[7; 32]).expect("32 raw bytes are a key"),
            mode: SigningMode::Require,
            link_id: 1,
        }),
        ..link("signed")
    });
    let links = [plain, ground, local, signed];
    let mut now = Instant::ZERO;
    let mut warnings = 0u64;
    for piece in Forge::dialect().script(data) {
        let from = links[usize::from(piece.meta & 3)];
        now += Duration::from_millis(20 * u64::from(piece.meta).pow(3));
        if core.poll_timeout().is_some_and(|due| due <= now) {
            core.handle_timeout(now);
        }
        core.handle_bytes(now, from, &piece.bytes, piece.meta & 4 != 0);
        while let Some(transmit) = core.poll_transmit() {
            let frame = Frame::parse(&transmit.frame, table);
            if transmit.from == ROUTER_ITSELF {
                warnings += 1;
            }
            if transmit.verdict != Verdict::Forwarded || transmit.destinations.is_empty() {
                continue;
            }
            let frame = frame.expect("forwarded an invalid frame");
            let header = frame.header();
            assert!(
                transmit.from != signed || header.is_signed(),
                "forwarded an unsigned frame from a link that requires signatures"
            );
            assert!(
                transmit.from != ground
                    || !COMMAND_MSG_IDS.contains(&header.msg_id)
                    || header.sysid == 255,
                "forwarded a command from a sysid the ground station may not command as"
            );
            for destination in &transmit.destinations {
                let copy = transmit.frame_for(*destination);
                assert!(Frame::parse(copy, table).is_ok(), "a signed copy parses");
            }
        }
    }
    let span = now.saturating_duration_since(Instant::ZERO);
    let allowed = WARNING_KINDS * (span.as_nanos() / warn_interval.as_nanos().max(1) + 1) as u64;
    assert!(warnings <= allowed, "{warnings} warnings in {span:?}");
});
