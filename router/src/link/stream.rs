//! Moves bytes between a connected byte stream (serial port, TCP connection) and the router until
//! the stream fails: reads go to the router as they come, queued frames are written in batches.

use std::future::Future;
use std::io;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::sync::mpsc;

use super::backoff::Backoff;
use crate::{LinkInput, LinkOptions, LinkSink, RawFrame, RouterHandle, LINK_QUEUE_LEN};

/// Read buffer: a few frames' worth (the largest frame is 280 bytes).
const READ_BUF_LEN: usize = 4096;
/// Frames already queued are coalesced into one write of at most this many bytes.
const WRITE_BATCH_LEN: usize = 16 * 1024;

/// Why the stream stopped.
#[derive(Debug)]
pub enum StreamEnd {
    /// Read or write failed, or the peer closed: reopen.
    Failed(io::Error),
    /// The router is gone: the link task ends.
    RouterClosed,
}

/// Pumps until the stream fails. Reading and writing run concurrently so a peer that does not
/// read (a full pty or socket buffer) never stops the frames coming from it. Reads wait for room
/// in this link's own input queue only: a flooding peer slows itself down, nobody else.
pub async fn pump<S>(
    stream: S,
    input: &LinkInput,
    outbound: &mut mpsc::Receiver<RawFrame>,
) -> StreamEnd
where
    S: AsyncRead + AsyncWrite,
{
    let (mut reader, mut writer) = tokio::io::split(stream);
    let read_loop = async {
        let mut buf = vec![0u8; READ_BUF_LEN];
        loop {
            match reader.read(&mut buf).await {
                Ok(0) => return StreamEnd::Failed(io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => {
                    if input.send(buf[..n].to_vec(), false).await.is_err() {
                        return StreamEnd::RouterClosed;
                    }
                }
                Err(e) => return StreamEnd::Failed(e),
            }
        }
    };
    let write_loop = async {
        let mut batch = Vec::with_capacity(WRITE_BATCH_LEN);
        loop {
            let Some(frame) = outbound.recv().await else {
                return StreamEnd::RouterClosed;
            };
            batch.clear();
            batch.extend_from_slice(&frame);
            while batch.len() < WRITE_BATCH_LEN {
                match outbound.try_recv() {
                    Ok(frame) => batch.extend_from_slice(&frame),
                    Err(_) => break,
                }
            }
            if let Err(e) = writer.write_all(&batch).await {
                return StreamEnd::Failed(e);
            }
            if let Err(e) = writer.flush().await {
                return StreamEnd::Failed(e);
            }
        }
    };
    tokio::select! {
        end = read_loop => end,
        end = write_loop => end,
    }
}

/// Runs a link over a stream that can disappear (serial port, TCP connection) until the router
/// stops: `open` is retried with backoff, the link is marked up while the stream works and down
/// while it is being reopened. `what` names the stream in logs (`serial port /dev/ttyACM0`).
pub async fn run_reconnecting<S, F, Fut>(
    what: String,
    options: LinkOptions,
    router: RouterHandle,
    mut open: F,
) where
    S: AsyncRead + AsyncWrite,
    F: FnMut() -> Fut,
    Fut: Future<Output = io::Result<S>>,
{
    let (tx, mut outbound) = mpsc::channel(LINK_QUEUE_LEN);
    let name = options.name.clone();
    let Ok(input) = router.attach(options, LinkSink::Frames(tx)).await else { return };
    let link = input.link();
    router.set_up(link, false).await;
    let mut backoff = Backoff::default();
    let mut reported_failure = false;
    loop {
        match open().await {
            Ok(stream) => {
                tracing::info!(link = %name, "{what} open");
                backoff.reset();
                reported_failure = false;
                router.set_up(link, true).await;
                let end = pump(stream, &input, &mut outbound).await;
                router.set_up(link, false).await;
                match end {
                    StreamEnd::RouterClosed => return,
                    StreamEnd::Failed(e) => {
                        tracing::warn!(link = %name, "{what} lost ({e}), reopening")
                    }
                }
            }
            Err(e) => {
                // Say it once per outage, not once per retry.
                if !reported_failure {
                    tracing::warn!(link = %name, "cannot open {what} ({e}), retrying");
                    reported_failure = true;
                }
                // Frames routed here before the router saw the link go down are stale: drop them.
                while outbound.try_recv().is_ok() {}
                tokio::time::sleep(backoff.next_delay()).await;
            }
        }
    }
}
