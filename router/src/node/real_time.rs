//! The real-time driver: one node as a peer of the router over its internal link, sleeping until
//! the node's `poll_timeout` or the next frame, whichever comes first.

use std::time::Duration;

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::{Decoder, MAX_FRAME_LEN};
use tokio::time::Instant as TokioInstant;

use super::{is_due, DriveEnd, Node, Wire};
use crate::clock::Epoch;
use crate::InternalLink;

/// Runs `node` until it is done, `deadline` (from the start) passes, the router closes or
/// Ctrl-C. The node's epoch is the start of the call. It sleeps until the node's next timer but
/// never longer than `max_idle`, so a node that watches outside state (a stop flag) is called
/// at least that often.
pub async fn drive(
    node: &mut dyn Node,
    link: &mut InternalLink,
    max_idle: Duration,
    deadline: Option<Duration>,
) -> DriveEnd {
    let epoch = Epoch::now();
    let start = TokioInstant::now();
    let mut decoder: Decoder<MavMessage> = Decoder::new();
    let mut wire = Wire::new();
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    loop {
        if deadline.is_some_and(|d| start.elapsed() >= d) {
            return DriveEnd::Deadline;
        }
        let now = epoch.instant();
        if is_due(node, now) {
            node.handle_timeout(now);
        }
        if send_all(node, link, &mut wire).await.is_err() {
            return DriveEnd::RouterClosed;
        }
        if node.done() {
            return DriveEnd::Done;
        }
        let idle_until = TokioInstant::now() + max_idle;
        let wake = node
            .poll_timeout()
            .and_then(|t| epoch.to_tokio(t))
            .map_or(idle_until, |t| t.min(idle_until));
        let wake = deadline.map_or(wake, |d| wake.min(start + d));
        tokio::select! {
            frame = link.rx.recv() => {
                let Some(frame) = frame else { return DriveEnd::RouterClosed };
                let now = epoch.instant();
                for event in decoder.feed(&frame) {
                    match event {
                        Ok(decoded) => node.handle_message(now, &decoded.header, &decoded.message),
                        Err(e) => tracing::debug!("undecodable frame from the router: {e:?}"),
                    }
                }
            }
            () = tokio::time::sleep_until(wake) => {}
            _ = &mut ctrl_c => return DriveEnd::Interrupted,
        }
    }
}

/// Encodes and queues everything `node` has to send.
async fn send_all(
    node: &mut dyn Node,
    link: &mut InternalLink,
    wire: &mut Wire,
) -> Result<(), crate::RouterClosed> {
    while let Some((sender, message)) = node.poll_transmit() {
        let mut frame = [0u8; MAX_FRAME_LEN];
        match wire.encode(sender, &message, &mut frame) {
            Some(len) => {
                link.tx.send(frame[..len].to_vec()).await.map_err(|_| crate::RouterClosed)?
            }
            None => tracing::warn!("cannot encode {message:?}"),
        }
    }
    Ok(())
}
