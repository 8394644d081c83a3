//! Asking an autopilot for the messages a peer needs, sans-IO: MAV_CMD_SET_MESSAGE_INTERVAL per
//! message (REQUEST_DATA_STREAM as ArduPilot's fallback), repeated until each message arrives, and a
//! clear warning when one does not. Real autopilots stream nothing on an extra port unless asked.

// REQUEST_DATA_STREAM and MAV_DATA_STREAM are deprecated in common.xml, but ArduPilot's legacy
// stream rates still follow them: the fallback needs them.
#![allow(deprecated)]

use propsonar_dialect::propsonar::{
    MavCmd, MavDataStream, MavMessage, ATTITUDE_DATA, COMMAND_LONG_DATA, LOCAL_POSITION_NED_DATA,
    REQUEST_DATA_STREAM_DATA,
};
use propsonar_dialect::MessageData;

use crate::modes::Flavour;
use propsonar_time::{Duration, Instant};

/// Ask again this long after a request that brought nothing (s).
pub const REQUEST_RETRY_S: f64 = 1.0;
/// Warn when a wanted message has not arrived this long after the first request (s).
pub const MISSING_WARN_S: f64 = 3.0;
/// Repeat the warning at most this often (s).
const WARN_REPEAT_S: f64 = 10.0;
/// A message not seen for this long counts as missing again (s): streams can be reset by a
/// reboot or another peer's request.
const SEEN_FRESH_S: f64 = 2.0;
/// ArduPilot's legacy stream groups: LOCAL_POSITION_NED is in POSITION, ATTITUDE in EXTRA1.
const DATA_STREAM_POSITION: MavDataStream = MavDataStream::MAV_DATA_STREAM_POSITION;
const DATA_STREAM_EXTRA1: MavDataStream = MavDataStream::MAV_DATA_STREAM_EXTRA1;
/// Microseconds per second (SET_MESSAGE_INTERVAL takes the interval in us).
const US_PER_S: f64 = 1e6;
/// A timer kept as a difference of `f64` seconds is reported this much late, so a call at the
/// reported time always finds it due (the subtraction rounds).
pub(crate) const F64_TIMER_SLACK: Duration = Duration::from_micros(1);

/// One message a peer needs, at a rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Wanted {
    message_id: u32,
    name: &'static str,
    rate_hz: f64,
    /// ArduPilot's legacy stream group carrying it.
    data_stream: MavDataStream,
    last_seen_s: Option<f64>,
}

/// Requests LOCAL_POSITION_NED and ATTITUDE from one autopilot until they arrive.
#[derive(Debug, Clone)]
pub struct StreamRequester {
    wanted: Vec<Wanted>,
    target: Option<(u8, u8, Flavour)>,
    first_request_s: Option<f64>,
    next_request_s: f64,
    attempts: u32,
    next_warn_s: f64,
    /// Who is asking, for the warning ("mission", "sensor-only").
    who: &'static str,
}

/// The message id of LOCAL_POSITION_NED.
pub const LOCAL_POSITION_NED_ID: u32 = LOCAL_POSITION_NED_DATA::ID;
/// The message id of ATTITUDE.
pub const ATTITUDE_ID: u32 = ATTITUDE_DATA::ID;

impl StreamRequester {
    /// Wants LOCAL_POSITION_NED and ATTITUDE at `rate_hz`; `who` names the asker in warnings.
    pub fn position_and_attitude(rate_hz: f64, who: &'static str) -> Self {
        let wanted = |message_id, name, data_stream| Wanted {
            message_id,
            name,
            rate_hz,
            data_stream,
            last_seen_s: None,
        };
        StreamRequester {
            wanted: vec![
                wanted(LOCAL_POSITION_NED_ID, "LOCAL_POSITION_NED", DATA_STREAM_POSITION),
                wanted(ATTITUDE_ID, "ATTITUDE", DATA_STREAM_EXTRA1),
            ],
            target: None,
            first_request_s: None,
            next_request_s: f64::NEG_INFINITY,
            attempts: 0,
            next_warn_s: f64::NEG_INFINITY,
            who,
        }
    }

    /// The autopilot to ask (from its HEARTBEAT). Asking starts at the next `poll`.
    pub fn set_target(&mut self, system_id: u8, component_id: u8, flavour: Flavour) {
        if self.target.is_none_or(|t| (t.0, t.1) != (system_id, component_id)) {
            self.target = Some((system_id, component_id, flavour));
            self.next_request_s = f64::NEG_INFINITY;
        }
    }

    /// A message from the target arrived.
    pub fn saw(&mut self, now: Instant, message_id: u32) {
        let now_s = now.as_secs_f64();
        for w in self.wanted.iter_mut().filter(|w| w.message_id == message_id) {
            w.last_seen_s = Some(now_s);
        }
        // everything arrives: the next request is a first one again (what `poll` would find)
        if self.wanted.iter().all(|w| Self::fresh(w, now_s)) {
            self.first_request_s = None;
        }
    }

    /// True when every wanted message arrived recently.
    pub fn all_arriving(&self, now: Instant) -> bool {
        self.wanted.iter().all(|w| Self::fresh(w, now.as_secs_f64()))
    }

    /// Requests sent so far (retries included).
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    fn fresh(w: &Wanted, now_s: f64) -> bool {
        w.last_seen_s.is_some_and(|t| now_s - t <= SEEN_FRESH_S)
    }

    /// When [`Self::poll`] next has work: a request once something is missing and the retry time
    /// has come, the missing-message warning, or the moment a wanted message goes stale (`None`:
    /// no target yet). A call before then sends nothing.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.target?;
        let stale = self
            .wanted
            .iter()
            .map(|w| {
                w.last_seen_s.map_or(Instant::ZERO, |t| {
                    Instant::at_or_after_secs_f64(t + SEEN_FRESH_S) + F64_TIMER_SLACK
                })
            })
            .min()?;
        let mut due = stale.max(Instant::at_or_after_secs_f64(self.next_request_s));
        if let Some(t0) = self.first_request_s {
            let warn_s = (t0 + MISSING_WARN_S).max(self.next_warn_s);
            due = due.min(stale.max(Instant::at_or_after_secs_f64(warn_s) + F64_TIMER_SLACK));
        }
        Some(due)
    }

    /// Requests due at `now`, handed to `send`; logs a warning when something is still missing
    /// `MISSING_WARN_S` after the first request.
    pub fn poll(&mut self, now: Instant, mut send: impl FnMut(MavMessage)) {
        let now_s = now.as_secs_f64();
        let Some((sys, comp, flavour)) = self.target else { return };
        let missing: Vec<Wanted> =
            self.wanted.iter().copied().filter(|w| !Self::fresh(w, now_s)).collect();
        if missing.is_empty() {
            self.first_request_s = None;
            return;
        }
        if now_s >= self.next_request_s {
            self.next_request_s = now_s + REQUEST_RETRY_S;
            let retry = self.first_request_s.is_some();
            self.first_request_s.get_or_insert(now_s);
            self.attempts += 1;
            for w in &missing {
                send(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    param1: w.message_id as f32,
                    param2: (US_PER_S / w.rate_hz) as f32,
                    command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    target_system: sys,
                    target_component: comp,
                    ..Default::default()
                }));
                if flavour == Flavour::ArduPilot && retry {
                    send(MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
                        req_message_rate: w.rate_hz.round().clamp(1.0, f64::from(u16::MAX)) as u16,
                        target_system: sys,
                        target_component: comp,
                        req_stream_id: w.data_stream,
                        start_stop: 1,
                    }));
                }
            }
        }
        let asked_for_s = self.first_request_s.map_or(0.0, |t0| now_s - t0);
        if asked_for_s >= MISSING_WARN_S && now_s >= self.next_warn_s {
            self.next_warn_s = now_s + WARN_REPEAT_S;
            let names: Vec<&str> = missing.iter().map(|w| w.name).collect();
            tracing::warn!(
                who = self.who,
                autopilot = %flavour,
                system_id = sys,
                component_id = comp,
                attempts = self.attempts,
                "no {} from the autopilot {asked_for_s:.0} s after asking (SET_MESSAGE_INTERVAL{}): \
                 check the port's stream settings (ArduPilot MAVn_*/SRn_*, PX4 MAV_n_MODE/RATE)",
                names.join(", "),
                if flavour == Flavour::ArduPilot { " and REQUEST_DATA_STREAM" } else { "" },
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(now_s: f64) -> Instant {
        Instant::from_secs_f64(now_s)
    }

    fn drain(r: &mut StreamRequester, now_s: f64) -> Vec<MavMessage> {
        let mut out = Vec::new();
        r.poll(at(now_s), |m| out.push(m));
        out
    }

    #[test]
    fn asks_until_the_messages_arrive_with_the_ardupilot_fallback_on_retries() {
        let mut r = StreamRequester::position_and_attitude(20.0, "test");
        assert!(drain(&mut r, 0.0).is_empty(), "no target, no request");
        r.set_target(1, 1, Flavour::ArduPilot);
        let first = drain(&mut r, 0.0);
        let intervals: Vec<(f32, f32)> = first
            .iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c)
                    if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL =>
                {
                    Some((c.param1, c.param2))
                }
                _ => None,
            })
            .collect();
        assert_eq!(intervals, vec![(32.0, 50_000.0), (30.0, 50_000.0)]);
        assert_eq!(first.len(), 2, "no legacy request on the first try");
        assert!(drain(&mut r, 0.5).is_empty(), "not before the retry time");
        let retry = drain(&mut r, 1.0);
        assert_eq!(retry.len(), 4, "SET_MESSAGE_INTERVAL + REQUEST_DATA_STREAM for each");
        let legacy = retry.iter().any(|m| matches!(m, MavMessage::REQUEST_DATA_STREAM(d) if d.req_stream_id == MavDataStream::MAV_DATA_STREAM_POSITION && d.req_message_rate == 20 && d.start_stop == 1));
        assert!(legacy, "{retry:?}");
        // position arrives: only attitude is asked for from now on
        r.saw(at(1.5), LOCAL_POSITION_NED_ID);
        let third = drain(&mut r, 2.0);
        assert!(third
            .iter()
            .all(|m| !matches!(m, MavMessage::COMMAND_LONG(c) if c.param1 == 32.0)));
        assert!(!third.is_empty());
        r.saw(at(2.1), ATTITUDE_ID);
        r.saw(at(2.1), LOCAL_POSITION_NED_ID);
        assert!(r.all_arriving(at(2.2)));
        assert!(drain(&mut r, 3.5).is_empty(), "everything arrives: quiet");
        // the stream stops: asked for again
        assert!(!drain(&mut r, 10.0).is_empty());
    }

    #[test]
    fn px4_gets_no_legacy_request() {
        let mut r = StreamRequester::position_and_attitude(20.0, "test");
        r.set_target(1, 1, Flavour::Px4);
        for t in [0.0, 1.0, 2.0, 3.0] {
            let sent = drain(&mut r, t);
            assert!(sent.iter().all(|m| matches!(m, MavMessage::COMMAND_LONG(_))), "{sent:?}");
        }
        assert_eq!(r.attempts(), 4);
    }

    #[test]
    fn poll_timeout_says_when_the_next_request_or_staleness_is_due() {
        let mut r = StreamRequester::position_and_attitude(20.0, "test");
        assert_eq!(r.poll_timeout(), None, "no target");
        r.set_target(1, 1, Flavour::Px4);
        assert_eq!(r.poll_timeout(), Some(Instant::ZERO), "ask at once");
        assert_eq!(drain(&mut r, 0.0).len(), 2);
        assert_eq!(r.poll_timeout(), Some(at(REQUEST_RETRY_S)), "the retry");
        r.saw(at(0.3), LOCAL_POSITION_NED_ID);
        r.saw(at(0.3), ATTITUDE_ID);
        let stale = r.poll_timeout().expect("armed");
        assert!(stale > at(0.3 + SEEN_FRESH_S) && stale < at(0.31 + SEEN_FRESH_S), "{stale:?}");
        assert!(drain(&mut r, stale.as_secs_f64() - 0.01).is_empty(), "still fresh");
        assert_eq!(drain(&mut r, stale.as_secs_f64()).len(), 2, "stale at its timeout: asked");
    }
}
