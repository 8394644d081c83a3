//! The sans-IO routing path allocates nothing per frame in steady state: once the routes are
//! learned and the core's recycled buffers are warm, feeding datagrams, draining and recycling
//! the transmits makes no heap allocation (issue #12). A test binary of its own: it installs a
//! counting global allocator (the router bench's, shared), counting this test thread only.

#[path = "../benches/router_udp/alloc_count.rs"]
mod alloc_count;

use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::{COMMAND_LONG_DATA, HEARTBEAT_DATA, SYSTEM_TIME_DATA};
use propsonar_dialect::MavMessage;
use propsonar_router::mavframe::MessageTable;
use propsonar_router::{LinkId, LinkOptions, RouterCore, RouterOptions, Transmit, Verdict};
use propsonar_time::{Duration, Instant};

#[global_allocator]
static ALLOCATOR: alloc_count::Counting = alloc_count::Counting;

/// Rounds routed before counting (routes learned, buffers recycled) and while counting.
const WARM_UP_ROUNDS: u64 = 50;
const COUNTED_ROUNDS: u64 = 2_000;

fn frame(ids: (u8, u8), message: &MavMessage) -> Vec<u8> {
    let header = MavHeader { system_id: u32::from(ids.0), component_id: ids.1, sequence: 0 };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, message, &mut buf).expect("the frame encodes");
    buf[..len].to_vec()
}

/// Autopilot, ground station and sensor links, and one round of their traffic: broadcasts, a
/// targeted command, and a datagram carrying two frames.
struct Traffic {
    autopilot: LinkId,
    gcs: LinkId,
    sensor: LinkId,
    heartbeat: Vec<u8>,
    command: Vec<u8>,
    two_frames: Vec<u8>,
}

impl Traffic {
    fn new(core: &mut RouterCore) -> Traffic {
        let link = |name: &str| LinkOptions { name: name.into(), ..LinkOptions::default() };
        let autopilot = core.add_link(link("autopilot"));
        let gcs = core.add_link(link("gcs"));
        let sensor = core.add_link(link("sensor"));
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let command = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::default()
        });
        let time = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA::default());
        let mut two_frames = frame((1, 158), &heartbeat);
        two_frames.extend(frame((1, 158), &time));
        Traffic {
            autopilot,
            gcs,
            sensor,
            heartbeat: frame((1, 1), &heartbeat),
            command: frame((255, 190), &command),
            two_frames,
        }
    }

    /// Routes one round at `now`, as the service does: feed, drain, deliver, recycle.
    fn round(&self, core: &mut RouterCore, now: Instant) -> usize {
        let mut forwarded = 0;
        for (from, bytes) in [
            (self.autopilot, &self.heartbeat[..]),
            (self.gcs, &self.command[..]),
            (self.sensor, &self.two_frames[..]),
        ] {
            core.handle_bytes(now, from, bytes, true);
            while let Some(transmit) = core.poll_transmit() {
                forwarded += deliver(&transmit);
                core.recycle(transmit);
            }
        }
        forwarded
    }
}

/// Destinations a transmit went to (reading its bytes as the I/O side would).
fn deliver(transmit: &Transmit) -> usize {
    assert_eq!(transmit.verdict, Verdict::Forwarded);
    transmit.destinations.iter().filter(|&&id| !transmit.frame_for(id).is_empty()).count()
}

/// Allocations made on this thread while routing `COUNTED_ROUNDS` rounds after warming up.
fn allocations_in_steady_state(options: RouterOptions) -> (u64, usize) {
    let mut core = RouterCore::new(options, MessageTable::propsonar());
    let traffic = Traffic::new(&mut core);
    // The ground station is heard first so the command has a source route and a target.
    core.handle_bytes(Instant::ZERO, traffic.gcs, &frame((255, 190), &heartbeat()), true);
    while let Some(transmit) = core.poll_transmit() {
        core.recycle(transmit);
    }
    let at = |round: u64| Instant::ZERO + Duration::from_millis(1 + round);
    for round in 0..WARM_UP_ROUNDS {
        traffic.round(&mut core, at(round));
    }
    alloc_count::mark_this_thread();
    let before = alloc_count::router_allocations();
    let mut forwarded = 0;
    for round in WARM_UP_ROUNDS..WARM_UP_ROUNDS + COUNTED_ROUNDS {
        forwarded += traffic.round(&mut core, at(round));
        if core.poll_timeout().is_some_and(|due| due <= at(round)) {
            core.handle_timeout(at(round));
        }
    }
    (alloc_count::router_allocations() - before, forwarded)
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
}

/// One test (the allocation count is process-wide, so the two cases must not overlap): dedup
/// off (the default) and on.
#[test]
fn routing_allocates_nothing_per_frame_in_steady_state() {
    // Every frame repeats each round (1 ms apart): a 500 us window forgets it before it comes back.
    let dedup =
        RouterOptions { dedup_window: Duration::from_micros(500), ..RouterOptions::default() };
    for (case, options) in [("dedup off", RouterOptions::default()), ("dedup on", dedup)] {
        let (allocations, forwarded) = allocations_in_steady_state(options);
        // Per round: the autopilot's heartbeat to 2 links, the command to the autopilot, the
        // sensor's two frames to 2 links each.
        assert_eq!(forwarded as u64, COUNTED_ROUNDS * 7, "{case}");
        assert_eq!(allocations, 0, "{case}: {allocations} allocations for {forwarded} frames sent");
    }
}
