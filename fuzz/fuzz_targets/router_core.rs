//! Fuzzes the router's sans-IO core: input chunks on three links (a chunk header byte picks the
//! link, the end-of-datagram flag and the time step). No panic, and every frame it forwards parses.
#![no_main]

use libfuzzer_sys::fuzz_target;
use propsonar_router::mavframe::{Frame, MessageTable};
use propsonar_router::{LinkOptions, RouterCore, RouterOptions, Verdict};
use propsonar_time::{Duration, Instant};

/// Bytes of input per chunk after its header byte.
const CHUNK_LEN: usize = 64;

fuzz_target!(|data: &[u8]| {
    let table = MessageTable::propsonar();
    let options =
        RouterOptions { dedup_window: Duration::from_millis(100), ..RouterOptions::default() };
    let mut core = RouterCore::new(options, table);
    let links: Vec<_> = ["a", "b", "c"]
        .iter()
        .map(|name| core.add_link(LinkOptions { name: (*name).into(), ..LinkOptions::default() }))
        .collect();
    let mut now = Instant::ZERO;
    for chunk in data.chunks(CHUNK_LEN + 1) {
        let Some((&header, bytes)) = chunk.split_first() else { continue };
        let link = links[usize::from(header % 3)];
        now += Duration::from_millis(u64::from(header >> 3));
        if core.poll_timeout().is_some_and(|due| due <= now) {
            core.handle_timeout(now);
        }
        core.handle_bytes(now, link, bytes, header & 4 != 0);
        while let Some(transmit) = core.poll_transmit() {
            if transmit.verdict == Verdict::Forwarded && !transmit.destinations.is_empty() {
                assert!(Frame::parse(&transmit.frame, table).is_ok(), "forwarded an invalid frame");
            }
        }
    }
});
