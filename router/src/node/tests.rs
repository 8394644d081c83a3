//! The node drivers on virtual time: timers, ordering within a step, real frames, link faults.

use super::fault::{FaultyNode, LinkFault};
use super::*;
use propsonar_dialect::propsonar::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};

fn heartbeat(custom_mode: u32) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// Sends a numbered HEARTBEAT every period and records what it hears.
#[derive(Debug)]
struct Beacon {
    id: Sender,
    sent: u32,
    heard: Vec<(Instant, Sender, u8, u32)>,
    fired: Vec<Instant>,
}

impl Beacon {
    fn new(id: Sender, first: Instant, period: Duration) -> PeriodicNode<Beacon> {
        let beacon = Beacon { id, sent: 0, heard: Vec::new(), fired: Vec::new() };
        PeriodicNode::new(beacon, Periodic::new(first, period))
    }
}

impl OnPeriod for Beacon {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        if let MavMessage::HEARTBEAT(hb) = message {
            let from = (u8::try_from(header.system_id).unwrap_or(0), header.component_id);
            self.heard.push((now, from, header.sequence, hb.custom_mode));
        }
    }
    fn on_period(&mut self, now: Instant, outbox: &mut Outbox) {
        self.fired.push(now);
        outbox.push(self.id, heartbeat(self.sent));
        self.sent += 1;
    }
}

const MS: Duration = Duration::from_millis(1);

#[test]
fn the_virtual_driver_jumps_to_the_earliest_timer_and_delivers_real_frames() {
    let mut a = Beacon::new((1, 1), Instant::ZERO, 10 * MS);
    let mut b = Beacon::new((2, 1), Instant::from_millis(3), 25 * MS);
    let mut driver = VirtualDriver::new();
    driver.connect(0, 1);
    driver.connect(1, 0);
    let mut steps = Vec::new();
    while let Some(t) = driver.step(&mut [&mut a, &mut b]) {
        if t > Instant::from_millis(60) {
            break;
        }
        steps.push(t.as_nanos() / 1_000_000);
    }
    // only the timers' instants, merged, each once
    assert_eq!(steps, [0, 3, 10, 20, 28, 30, 40, 50, 53, 60]);
    // the step past the break (70 ms) was taken too
    assert_eq!(a.fired.len(), 8, "{:?}", a.fired);
    // b heard a's frames at a's times, numbered 0, 1, 2... by the wire
    let seqs: Vec<u8> = b.heard.iter().map(|h| h.2).collect();
    assert_eq!(seqs, [0, 1, 2, 3, 4, 5, 6, 7]);
    assert!(b.heard.iter().all(|h| h.1 == (1, 1)));
    assert_eq!(b.heard[2].0, Instant::from_millis(20));
    assert_eq!(a.heard.iter().map(|h| h.3).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(driver.wire_errors(), 0);
}

#[test]
fn a_reply_to_a_message_leaves_at_the_sender_s_next_visit_and_order_is_slice_order() {
    // a echoes nothing; both fire at the same instants: b (second) hears a in the same step,
    // a (first) hears b's message of that step in the same step too (delivered as b is visited)
    let mut a = Beacon::new((1, 1), Instant::ZERO, 10 * MS);
    let mut b = Beacon::new((2, 1), Instant::ZERO, 10 * MS);
    let mut driver = VirtualDriver::new();
    driver.connect(0, 1);
    driver.connect(1, 0);
    for _ in 0..3 {
        driver.step(&mut [&mut a, &mut b]);
    }
    assert_eq!(b.heard.iter().map(|h| h.0).collect::<Vec<_>>(), a.fired);
    assert_eq!(a.heard.iter().map(|h| h.0).collect::<Vec<_>>(), b.fired);
}

#[test]
fn a_faulty_route_loses_its_drop_window_and_a_seeded_share() {
    let run = |fault: LinkFault| {
        let mut a = Beacon::new((1, 1), Instant::ZERO, MS);
        let mut b = Beacon::new((2, 1), Instant::MAX, MS);
        let mut driver = VirtualDriver::new();
        let route = driver.connect_faulty(0, 1, fault);
        while driver.step(&mut [&mut a, &mut b]).is_some_and(|t| t < Instant::from_millis(1000)) {}
        (b.heard.iter().map(|h| h.0).collect::<Vec<_>>(), driver.lost(route))
    };
    let window = LinkFault::new(7).with_drop(Instant::from_millis(100), 50 * MS);
    let (heard, lost) = run(window);
    assert_eq!(lost, 50);
    assert!(heard.iter().all(|&t| t < Instant::from_millis(100) || t >= Instant::from_millis(150)));
    let (heard, lost) = run(LinkFault::new(7).with_loss(0.25));
    // 0..=1000 ms: the step at 1000 ms is taken before the loop ends
    assert_eq!(heard.len() as u64 + lost, 1001);
    assert!((200..300).contains(&lost), "seed 7: lost {lost} of 1000 at p = 0.25");
    assert_eq!(run(LinkFault::new(7).with_loss(0.25)).0, heard, "seeded: the same losses");
    assert_ne!(run(LinkFault::new(8).with_loss(0.25)).0, heard, "another seed, other losses");
}

#[test]
fn a_faulty_node_loses_both_ways_in_its_window() {
    let fault = LinkFault::new(1).with_drop(Instant::from_millis(20), 20 * MS);
    let mut a = FaultyNode::new(Beacon::new((1, 1), Instant::ZERO, 10 * MS), fault);
    let mut b = Beacon::new((2, 1), Instant::from_millis(5), 10 * MS);
    let mut driver = VirtualDriver::new();
    driver.connect(0, 1);
    driver.connect(1, 0);
    while driver.step(&mut [&mut a, &mut b]).is_some_and(|t| t < Instant::from_millis(60)) {}
    let ms = |v: Vec<Instant>| v.into_iter().map(|t| t.as_nanos() / 1_000_000).collect::<Vec<_>>();
    assert_eq!(ms(b.heard.iter().map(|h| h.0).collect()), [0, 10, 40, 50, 60]);
    assert_eq!(ms(a.inner.heard.iter().map(|h| h.0).collect()), [5, 15, 45, 55]);
    assert_eq!(a.fault.lost, 4);
}

#[test]
fn a_periodic_timer_skips_ahead_when_called_late() {
    let mut t = Periodic::new(Instant::ZERO, 10 * MS);
    assert!(t.fire(Instant::ZERO));
    assert!(!t.fire(Instant::from_millis(9)));
    assert!(t.fire(Instant::from_millis(10)));
    assert!(t.fire(Instant::from_millis(95)), "late");
    assert_eq!(t.next(), Instant::from_millis(105));
}

#[test]
fn run_stops_when_the_watched_node_is_done_or_at_the_deadline() {
    let mut a = Beacon::new((1, 1), Instant::ZERO, 10 * MS);
    let mut driver = VirtualDriver::new();
    let end = driver.run(&mut [&mut a], 0, Instant::from_millis(100));
    assert_eq!(end, DriveEnd::Deadline);
    assert_eq!(driver.now(), Instant::from_millis(100));
}
