//! Time as the app sees it: `poll_timeout` says exactly when `poll` has work (a main loop that
//! polls only then sends what one polling all the time sends), and nothing changes after 2^32 ms
//! (49.7 days) of uptime, where a `u32` millisecond clock would wrap.

use propsonar_dialect::propsonar::{MavCmd, MavMessage, MavParamType, PARAM_REQUEST_LIST_DATA};
use propsonar_firmware::led::LedState;
use propsonar_firmware::Port;
use propsonar_time::{Duration, Instant};

use crate::only;
use crate::support::{block_duration, param_set, sensor_command, Bench, Scene, FS, SENSOR};

/// One nanosecond: "just before" a timeout.
const TICK: Duration = Duration::from_nanos(1);
/// The instant a `u32` millisecond clock wraps.
const WRAP_MS: u64 = 1 << 32;

fn set_max_dist(value: f32) -> MavMessage {
    param_set("PSN_MAX_DIST", value, MavParamType::MAV_PARAM_TYPE_REAL32)
}

fn request_list() -> MavMessage {
    MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: SENSOR.0,
        target_component: SENSOR.1,
    })
}

/// Polls at `t`, returns the kinds of message the poll sent on TELEM.
fn poll_at(b: &mut Bench, t: Instant) -> Vec<&'static str> {
    b.now = t;
    b.tick();
    b.take(Port::Telem).iter().map(|(_, m)| message_name(m)).collect()
}

fn message_name(m: &MavMessage) -> &'static str {
    use propsonar_dialect::mavlink_core::Message;
    m.message_name()
}

#[test]
fn nothing_is_sent_before_the_timeout_and_what_is_due_at_it() {
    let mut b = Bench::new();
    assert_eq!(b.app.poll_timeout(), Some(Instant::ZERO), "HEARTBEAT and status due at boot");
    assert_eq!(poll_at(&mut b, Instant::ZERO), ["HEARTBEAT", "PROPSONAR_STATUS"]);
    let next = b.app.poll_timeout().expect("the heartbeat always runs");
    assert_eq!(next, Instant::from_millis(1000));
    assert!(poll_at(&mut b, next - TICK).is_empty());
    assert_eq!(poll_at(&mut b, next), ["HEARTBEAT", "PROPSONAR_STATUS"]);

    // With estimates the delay series runs too, at its own 5 Hz (PSN_DS_RATE's default).
    b.play(&mut Scene::render(0.3, Some(1.0), 0.02, 71));
    b.take(Port::Telem);
    let series_at = b.app.poll_timeout().expect("series due");
    assert!(series_at > b.now, "everything due was sent while playing");
    assert!(poll_at(&mut b, series_at - TICK).is_empty());
    assert_eq!(poll_at(&mut b, series_at), ["PROPSONAR_DELAY_SERIES"]);
    assert_eq!(b.app.poll_timeout(), Some(series_at + Duration::from_millis(200)));
}

#[test]
fn parameter_changes_are_persisted_at_the_debounce_timeout() {
    let mut b = Bench::new();
    poll_at(&mut b, Instant::ZERO);
    b.now = Instant::from_millis(100);
    b.send(Port::Telem, &set_max_dist(1.5));
    b.take(Port::Telem);
    // The heartbeat is at 1 s; the write is due 500 ms after the change.
    let persist_at = Instant::from_millis(600);
    assert_eq!(b.app.poll_timeout(), Some(persist_at));
    poll_at(&mut b, persist_at - TICK);
    assert!(b.app.take_persist_request().is_none());
    poll_at(&mut b, persist_at);
    assert!(b.app.take_persist_request().is_some());
    // A write under way: nothing more to persist until the board answers.
    assert_eq!(b.app.poll_timeout(), Some(Instant::from_millis(1000)));
    b.app.on_persisted(true);
    assert_eq!(b.app.poll_timeout(), Some(Instant::from_millis(1000)));
}

#[test]
fn pending_work_makes_the_timeout_now() {
    let mut b = Bench::new();
    poll_at(&mut b, Instant::ZERO);
    b.now = Instant::from_millis(10);
    // PARAM_REQUEST_LIST: 10 parameters per poll until all are sent.
    let bytes = b.encode(&request_list());
    b.app.on_bytes(b.now, Port::Telem, &bytes);
    assert_eq!(b.app.poll_timeout(), Some(b.now));
    // A reboot with a change not yet written: the write is due at once, not after the debounce.
    let mut r = Bench::new();
    poll_at(&mut r, Instant::ZERO);
    r.now = Instant::from_millis(20);
    r.send(Port::Telem, &set_max_dist(1.5));
    let bytes = r.encode(&sensor_command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0.0));
    r.app.on_bytes(r.now, Port::Telem, &bytes);
    assert_eq!(r.app.poll_timeout(), Some(r.now));
    r.step(true);
    assert!(r.app.take_persist_request().is_some(), "written before the reboot");
}

/// Plays `scene` through `b` as the board does, with the clock also stepping every millisecond
/// between blocks; a PARAM_SET, a PARAM_REQUEST_LIST and a reboot arrive on the way, and every
/// record the app asks to persist is written. Polls at every step, or (`only_when_due`) only when
/// the timeout has come, as firmware/src/main.rs does.
fn drive(b: &mut Bench, mut scene: Scene, only_when_due: bool) {
    let mut block_at = b.now;
    let mut blocks = 0;
    while let Some(block) = scene.next_block() {
        block_at += block_duration();
        let mut t = b.now;
        while t + Duration::from_millis(1) < block_at {
            t += Duration::from_millis(1);
            b.now = t;
            b.step(only_when_due);
            if let Some(image) = b.app.take_persist_request().map(<[u8]>::len) {
                assert!(image > 0);
                b.app.on_persisted(true);
            }
        }
        b.now = block_at;
        b.app.on_audio(b.now, &block);
        let input = match blocks {
            10 => Some(set_max_dist(1.5)),
            40 => Some(request_list()),
            90 => Some(set_max_dist(2.5)),
            95 => Some(sensor_command(MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0.0)),
            _ => None,
        };
        if let Some(msg) = input {
            let bytes = b.encode(&msg);
            b.app.on_bytes(b.now, Port::Telem, &bytes);
        }
        b.step(only_when_due);
        blocks += 1;
    }
}

#[test]
fn polling_only_at_the_timeouts_sends_what_polling_all_the_time_sends() {
    let scene = || Scene::render(2.6, Some(0.9), 0.02, 72);
    let mut always = Bench::new();
    drive(&mut always, scene(), false);
    let mut when_due = Bench::new();
    drive(&mut when_due, scene(), true);
    let sent = always.take_bytes(Port::Telem);
    assert!(sent.len() > 5_000, "{} bytes", sent.len());
    assert_eq!(when_due.take_bytes(Port::Telem), sent);
    assert_eq!(when_due.app.params(), always.app.params());
    assert!(when_due.app.take_reboot_request() && always.app.take_reboot_request());
}

#[test]
fn after_49_7_days_the_sensor_streams_as_after_boot() {
    // Start 1.5 s before the u32 millisecond wrap and run across it.
    let start = Instant::from_millis(WRAP_MS - 1500);
    let mut b = Bench::starting_at(start, &[]);
    b.play(&mut Scene::render(3.2, Some(0.8), 0.02, 73));
    assert!(b.now > Instant::from_millis(WRAP_MS));
    assert_eq!(b.app.led_state(b.now), LedState::Running);
    let msgs = b.take(Port::Telem);
    // The same counts as right after boot (streams.rs): 1 Hz at 0, 1, 2, 3 s.
    assert_eq!(only!(msgs, HEARTBEAT).len(), 4);
    let status = only!(msgs, PROPSONAR_STATUS);
    assert_eq!(status.len(), 4);
    let last = &status.last().expect("status").1;
    assert!((last.estimate_rate_hz - FS / 2048.0).abs() < 1.5, "{}", last.estimate_rate_hz);
    // time_boot_ms wraps as MAVLink's does, and steps by one frame period across the wrap.
    let ds = only!(msgs, DISTANCE_SENSOR);
    assert_eq!(ds.len(), (3.2 * f64::from(FS)) as usize / 1024 * 1024 / 2048);
    let steps: Vec<u32> =
        ds.windows(2).map(|w| w[1].1.time_boot_ms.wrapping_sub(w[0].1.time_boot_ms)).collect();
    assert!(steps.iter().all(|dt| (45..=48).contains(dt)), "{steps:?}");
    assert!(ds.windows(2).any(|w| w[1].1.time_boot_ms < w[0].1.time_boot_ms), "crossed the wrap");
    // PROPSONAR_STATUS.uptime_ms too: 1 s apart (to within the one-block poll granularity).
    let uptimes: Vec<u32> = status.iter().map(|(_, st)| st.uptime_ms).collect();
    for w in uptimes.windows(2) {
        assert!((977..=1023).contains(&w[1].wrapping_sub(w[0])), "uptime_ms {uptimes:?}");
    }
    assert!(uptimes.windows(2).any(|w| w[1] < w[0]), "uptime_ms wrapped: {uptimes:?}");
}

#[test]
fn the_persist_debounce_spans_the_49_7_day_wrap() {
    let mut b = Bench::starting_at(Instant::from_millis(WRAP_MS - 200), &[]);
    b.tick();
    b.send(Port::Telem, &set_max_dist(1.5));
    let persist_at = Instant::from_millis(WRAP_MS + 300);
    assert_eq!(b.app.poll_timeout(), Some(persist_at));
    b.idle(490.0);
    assert!(b.now < persist_at && b.app.take_persist_request().is_none(), "still debouncing");
    b.idle(20.0);
    assert!(b.app.take_persist_request().is_some(), "written 500 ms after the change");
}
