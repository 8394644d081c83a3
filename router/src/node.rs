//! Drives a sans-IO MAVLink component in real time as a peer of the router: frames from the
//! router's internal link are decoded and handed to it, its messages are encoded and queued back,
//! and it is ticked on a fixed period. Used by `propsonar mission` and `propsonar sitl`.

#[cfg(feature = "tokio")]
use std::time::Duration;

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;
#[cfg(feature = "tokio")]
use propsonar_dialect::{encode, Decoder, MavlinkVersion, MAX_FRAME_LEN};
#[cfg(feature = "tokio")]
use tokio::time::{Instant, MissedTickBehavior};

#[cfg(feature = "tokio")]
use crate::InternalLink;

/// A sans-IO component: messages in, messages out, ticks.
pub trait Component {
    /// A frame routed to us.
    fn handle_message(&mut self, now_s: f64, header: &MavHeader, message: &MavMessage);
    /// Called every tick period.
    fn tick(&mut self, now_s: f64);
    /// Next message to send, with its sender (sysid, compid).
    fn poll_transmit(&mut self) -> Option<((u8, u8), MavMessage)>;
    /// True when the component has nothing more to do.
    fn done(&self) -> bool {
        false
    }
}

/// Why driving stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveEnd {
    /// The component said it is done.
    Done,
    /// The deadline passed.
    Deadline,
    /// The router went away.
    RouterClosed,
    /// Ctrl-C.
    Interrupted,
}

#[cfg(feature = "tokio")]
/// Runs `component` until it is done, `deadline` passes, or Ctrl-C. Sequence numbers are kept per
/// sender.
pub async fn drive(
    component: &mut dyn Component,
    link: &mut InternalLink,
    tick: Duration,
    deadline: Option<Duration>,
) -> DriveEnd {
    let start = Instant::now();
    let mut ticker = tokio::time::interval(tick);
    ticker.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut decoder: Decoder<MavMessage> = Decoder::new();
    let mut sequences = std::collections::HashMap::<(u8, u8), u8>::new();
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    loop {
        let now_s = start.elapsed().as_secs_f64();
        if deadline.is_some_and(|d| start.elapsed() >= d) {
            return DriveEnd::Deadline;
        }
        tokio::select! {
            frame = link.rx.recv() => {
                let Some(frame) = frame else { return DriveEnd::RouterClosed };
                for event in decoder.feed(&frame) {
                    match event {
                        Ok(decoded) => component.handle_message(now_s, &decoded.header, &decoded.message),
                        Err(e) => tracing::debug!("undecodable frame from the router: {e:?}"),
                    }
                }
            }
            _ = ticker.tick() => {
                component.tick(now_s);
            }
            _ = &mut ctrl_c => return DriveEnd::Interrupted,
        }
        while let Some(((sys, comp), message)) = component.poll_transmit() {
            let seq = sequences.entry((sys, comp)).or_insert(0);
            let header =
                MavHeader { system_id: u32::from(sys), component_id: comp, sequence: *seq };
            *seq = seq.wrapping_add(1);
            let mut buf = [0u8; MAX_FRAME_LEN];
            match encode(MavlinkVersion::V2, header, &message, &mut buf) {
                Ok(len) => {
                    if link.tx.send(buf[..len].to_vec()).await.is_err() {
                        return DriveEnd::RouterClosed;
                    }
                }
                Err(e) => tracing::warn!("cannot encode {message:?}: {e:?}"),
            }
        }
        if component.done() {
            return DriveEnd::Done;
        }
    }
}
