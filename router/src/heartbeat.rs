//! The companion's own HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 1 Hz by
//! default): a sans-IO timer core ([`Heartbeat`]) fed with time only, and the task that drives it
//! over an internal link.

use propsonar_time::{Duration, Instant};

use propsonar_dialect::frame::{FrameWriter, MAX_FRAME_LEN};
use propsonar_dialect::propsonar::{
    MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, MINOR_MAVLINK_VERSION,
};
use propsonar_dialect::MavMessage;
use serde::Deserialize;

use crate::clock::Epoch;
use crate::InternalLink;

/// MAV_COMP_ID_ONBOARD_COMPUTER (common.xml): the companion computer's component id.
pub const ONBOARD_COMPUTER_COMPID: u8 = 191;
/// The vehicle's system id in the MAVLink default setup (ArduPilot SYSID_THISMAV, PX4 MAV_SYS_ID).
pub const DEFAULT_SYSID: u8 = 1;
/// Every MAVLink component sends HEARTBEAT at 1 Hz (mavlink.io, "Heartbeat/Connection Protocol").
pub const DEFAULT_RATE_HZ: f64 = 1.0;

/// `[heartbeat]` of the run config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeartbeatConfig {
    pub enabled: bool,
    pub system_id: u8,
    pub component_id: u8,
    pub rate_hz: f64,
}

impl Default for HeartbeatConfig {
    fn default() -> Self {
        HeartbeatConfig {
            enabled: true,
            system_id: DEFAULT_SYSID,
            component_id: ONBOARD_COMPUTER_COMPID,
            rate_hz: DEFAULT_RATE_HZ,
        }
    }
}

impl HeartbeatConfig {
    /// Time between two heartbeats; `None` if the rate is outside
    /// [`crate::config::limits::HEARTBEAT_RATE_HZ`].
    pub fn period(&self) -> Option<Duration> {
        crate::config::heartbeat_period(self.rate_hz).ok()
    }
}

/// Builds consecutive HEARTBEAT frames of one component (sequence numbers counting up).
#[derive(Debug)]
pub struct HeartbeatSource {
    writer: FrameWriter,
}

impl HeartbeatSource {
    pub fn new(system_id: u8, component_id: u8) -> Self {
        HeartbeatSource { writer: FrameWriter::new(system_id, component_id) }
    }

    /// The next HEARTBEAT frame (MAVLink 2).
    pub fn next_frame(&mut self) -> Vec<u8> {
        let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: MINOR_MAVLINK_VERSION,
        });
        let mut buf = [0u8; MAX_FRAME_LEN];
        // A HEARTBEAT (9-byte payload) always fits the 280-byte buffer and an 8-bit system id.
        self.writer.write(&message, &mut buf).map(<[u8]>::to_vec).unwrap_or_default()
    }
}

/// A wake-up later than this after its due time counts as late: the next heartbeat is then a whole
/// period after the late one (tokio's `interval` uses the same 5 ms tolerance).
pub const LATE_TOLERANCE: Duration = Duration::from_millis(5);

/// The heartbeat as a sans-IO timer: one frame due at the epoch, then one every period. Driven by
/// [`Heartbeat::poll_timeout`], [`Heartbeat::handle_timeout`] and [`Heartbeat::poll_transmit`].
#[derive(Debug)]
pub struct Heartbeat {
    source: HeartbeatSource,
    period: Duration,
    next_due: Instant,
    queued: Option<Vec<u8>>,
}

impl Heartbeat {
    /// The first heartbeat is due at the epoch (a component announces itself at once).
    pub fn new(config: &HeartbeatConfig, period: Duration) -> Self {
        Heartbeat {
            source: HeartbeatSource::new(config.system_id, config.component_id),
            period,
            next_due: Instant::ZERO,
            queued: None,
        }
    }

    /// When the next heartbeat is due.
    pub fn poll_timeout(&self) -> Option<Instant> {
        Some(self.next_due)
    }

    /// Queues a heartbeat if one is due at `now`. On time, the next is due one period after this
    /// one's due time (no drift); late by more than [`LATE_TOLERANCE`] (a loaded machine), one
    /// period after `now`: a late heartbeat is never followed by a burst.
    pub fn handle_timeout(&mut self, now: Instant) {
        if now < self.next_due {
            return;
        }
        self.queued = Some(self.source.next_frame());
        let late = now - self.next_due > LATE_TOLERANCE;
        self.next_due = if late { now + self.period } else { self.next_due + self.period };
    }

    /// The heartbeat frame queued by [`Heartbeat::handle_timeout`], if any.
    pub fn poll_transmit(&mut self) -> Option<Vec<u8>> {
        self.queued.take()
    }
}

/// Sends a heartbeat every `period` over `link` until the router stops; frames routed to the
/// heartbeat component are read and discarded. Sleeps until the core's next timeout.
pub async fn run(mut link: InternalLink, config: HeartbeatConfig, period: Duration) {
    let epoch = Epoch::now();
    let mut heartbeat = Heartbeat::new(&config, period);
    loop {
        heartbeat.handle_timeout(epoch.instant());
        while let Some(frame) = heartbeat.poll_transmit() {
            if link.tx.send(frame).await.is_err() {
                return;
            }
        }
        let due = heartbeat.poll_timeout().and_then(|at| epoch.to_tokio(at));
        tokio::select! {
            _ = Epoch::sleep_until(due) => {}
            frame = link.rx.recv() => {
                if frame.is_none() {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavframe::{Frame, MessageTable};

    #[test]
    fn heartbeat_frames_are_onboard_controller_with_counting_sequence() {
        let mut source = HeartbeatSource::new(1, ONBOARD_COMPUTER_COMPID);
        for seq in 0..3u8 {
            let bytes = source.next_frame();
            let frame = Frame::parse(&bytes, MessageTable::propsonar()).expect("valid heartbeat");
            let header = frame.header();
            assert_eq!((header.seq, header.sysid, header.compid, header.msg_id), (seq, 1, 191, 0));
            // Payload: custom_mode u32, type 18 (ONBOARD_CONTROLLER), autopilot 8 (INVALID),
            // base_mode 0, system_status 4 (ACTIVE), mavlink_version 3.
            assert_eq!(
                frame.payload(),
                &[0, 0, 0, 0, 18, 8, 0, 4, 3][..usize::from(header.payload_len)]
            );
        }
    }

    /// Due times of the heartbeats a core driven at `wakes` sends (`None`: no heartbeat then).
    fn sent_at(heartbeat: &mut Heartbeat, wakes_ms: &[u64]) -> Vec<Option<u64>> {
        wakes_ms
            .iter()
            .map(|&t| {
                heartbeat.handle_timeout(Instant::from_millis(t));
                heartbeat.poll_transmit().map(|_| t)
            })
            .collect()
    }

    #[test]
    fn heartbeats_are_due_every_period_from_the_epoch() {
        let period = Duration::from_millis(250);
        let mut heartbeat = Heartbeat::new(&HeartbeatConfig::default(), period);
        assert_eq!(heartbeat.poll_timeout(), Some(Instant::ZERO));
        let sent = sent_at(&mut heartbeat, &[0, 100, 249, 250, 252, 500]);
        assert_eq!(sent, [Some(0), None, None, Some(250), None, Some(500)]);
        // Woken 2 ms late (within the tolerance): the next one keeps the schedule.
        assert_eq!(sent_at(&mut heartbeat, &[752]), [Some(752)]);
        assert_eq!(heartbeat.poll_timeout(), Some(Instant::from_millis(1_000)));
    }

    #[test]
    fn a_late_heartbeat_is_not_followed_by_a_burst() {
        let period = Duration::from_millis(1_000);
        let mut heartbeat = Heartbeat::new(&HeartbeatConfig::default(), period);
        // Woken 3.5 periods late: one heartbeat, the next one period later, not three at once.
        let sent = sent_at(&mut heartbeat, &[3_500, 3_500, 4_000, 4_500]);
        assert_eq!(sent, [Some(3_500), None, None, Some(4_500)]);
    }

    #[test]
    fn period_follows_the_rate() {
        let config = HeartbeatConfig { rate_hz: 4.0, ..HeartbeatConfig::default() };
        assert_eq!(config.period(), Some(Duration::from_millis(250)));
        assert_eq!(HeartbeatConfig { rate_hz: 0.0, ..config }.period(), None);
    }
}
