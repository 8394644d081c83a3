//! Batched datagram receive for the UDP links: every datagram queued on a socket in one system
//! call (recvmmsg on Linux; one recv per call elsewhere), into buffers allocated once per link.
//! recvmmsg's message headers hold raw pointers (not `Send`, so not in a task's state): each
//! thread keeps one set, allocated once, used only within a call.
//!
//! Beside the bytes, each datagram's [`DatagramNotes`]: whether it was longer than the buffer
//! (MSG_TRUNC: counted as truncated, not silently cut) and how many datagrams the kernel dropped
//! on the socket since the last report (SO_RXQ_OVFL, enabled by [`enable_drop_counts`]; the
//! kernel reports its running count on each datagram, this keeps the last one seen).
//!
//! A short batch (fewer than [`BATCH`] datagrams) means the socket is drained: [`receive`] tells
//! the runtime so at once (it clears the socket's readiness) instead of spending one
//! more, empty, system call per wake-up to learn it. A datagram arriving after the receive sets
//! the readiness again (tokio's readiness ticks keep the clear from hiding it). Linux only: the
//! one-datagram receive elsewhere says nothing about what is left.

use std::net::SocketAddr;

use tokio::io::unix::AsyncFdReadyGuard;

use crate::DatagramNotes;

/// Datagrams taken per call at most.
pub const BATCH: usize = 16;
/// Bytes kept of one datagram. MAVLink datagrams are far smaller (mavlink-router reads at most
/// 1120 bytes of one); a longer one loses its tail, and with it only the frames in that tail
/// (counted: [`DatagramNotes::truncated`]).
pub const DATAGRAM_LEN: usize = 8192;

/// Receive buffers and what the last [`DatagramBatch::recv`] put in them.
pub struct DatagramBatch {
    buffers: Box<[[u8; DATAGRAM_LEN]; BATCH]>,
    received: Received,
    count: usize,
}

/// What the kernel said about each datagram of the last receive.
struct Received {
    lens: [usize; BATCH],
    from: [Option<SocketAddr>; BATCH],
    notes: [DatagramNotes; BATCH],
    /// The kernel's running count of datagrams dropped on the socket, as last reported.
    kernel_drops: u32,
}

/// Asks the kernel to report its count of datagrams dropped on `socket` (full receive buffer)
/// with each datagram (SO_RXQ_OVFL). Linux only; elsewhere drops go uncounted.
pub fn enable_drop_counts(socket: &std::net::UdpSocket) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    nix::sys::socket::setsockopt(socket, nix::sys::socket::sockopt::RxqOvfl, &1)?;
    let _ = socket;
    Ok(())
}

#[cfg(target_os = "linux")]
type Headers = nix::sys::socket::MultiHeaders<nix::sys::socket::SockaddrStorage>;

/// recvmmsg headers with room for the SO_RXQ_OVFL count of each datagram.
#[cfg(target_os = "linux")]
fn headers() -> Headers {
    Headers::preallocate(BATCH, Some(nix::cmsg_space!(u32)))
}

#[cfg(target_os = "linux")]
thread_local! {
    static HEADERS: std::cell::RefCell<Headers> = std::cell::RefCell::new(headers());
}

impl std::fmt::Debug for DatagramBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DatagramBatch").field("count", &self.count).finish()
    }
}

impl Default for DatagramBatch {
    fn default() -> Self {
        Self::new()
    }
}

impl DatagramBatch {
    pub fn new() -> Self {
        DatagramBatch {
            buffers: Box::new([[0; DATAGRAM_LEN]; BATCH]),
            received: Received {
                lens: [0; BATCH],
                from: [None; BATCH],
                notes: [DatagramNotes::default(); BATCH],
                kernel_drops: 0,
            },
            count: 0,
        }
    }

    /// Takes what the (non-blocking) socket has queued without waiting (WouldBlock when nothing
    /// is); returns how many datagrams. [`receive`] tells the runtime when the socket is drained.
    #[cfg(target_os = "linux")]
    pub fn recv(&mut self, socket: &std::net::UdpSocket) -> std::io::Result<usize> {
        self.recv_with(socket, nix::sys::socket::MsgFlags::MSG_DONTWAIT, BATCH)
    }

    /// Waits for the first datagram (up to the socket's receive timeout: WouldBlock then), then
    /// takes what else is queued without waiting, `at_most` datagrams in all (1 to [`BATCH`]);
    /// returns how many. With `at_most` 1 the kernel does not look for a second one, which costs
    /// about as much as taking it where datagrams come one at a time.
    #[cfg(target_os = "linux")]
    pub fn recv_waiting(
        &mut self,
        socket: &std::net::UdpSocket,
        at_most: usize,
    ) -> std::io::Result<usize> {
        self.recv_with(socket, nix::sys::socket::MsgFlags::MSG_WAITFORONE, at_most)
    }

    #[cfg(target_os = "linux")]
    fn recv_with(
        &mut self,
        socket: &std::net::UdpSocket,
        flags: nix::sys::socket::MsgFlags,
        at_most: usize,
    ) -> std::io::Result<usize> {
        use std::io::IoSliceMut;

        let (buffers, received) = (&mut self.buffers, &mut self.received);
        let count = HEADERS.with_borrow_mut(|headers| {
            let (count, control_cut) = if at_most <= 1 {
                // One slice, not a batch's worth built and dropped on every receive while
                // datagrams come one at a time.
                let mut one = [[IoSliceMut::new(&mut buffers[0][..])]];
                received.receive(socket, headers, &mut one, flags)?
            } else {
                let mut slices = buffers.each_mut().map(|b| [IoSliceMut::new(&mut b[..])]);
                received.receive(socket, headers, &mut slices[..at_most.min(BATCH)], flags)?
            };
            if control_cut {
                // The kernel writes each header's used control length back and nix never resets
                // it: a header that once got no count has no room for one. Drops make every
                // datagram carry the count (the length then stays), so this happens once, when
                // the first drops appear; the count is a running total, so none is lost.
                *headers = self::headers();
            }
            Ok::<usize, std::io::Error>(count)
        })?;
        self.count = count;
        Ok(count)
    }

    /// One datagram per call where recvmmsg is not available.
    #[cfg(not(target_os = "linux"))]
    pub fn recv(&mut self, socket: &std::net::UdpSocket) -> std::io::Result<usize> {
        let (n, from) = socket.recv_from(&mut self.buffers[0])?;
        self.received.lens[0] = n;
        self.received.notes[0] = DatagramNotes::default();
        self.received.from[0] = Some(from);
        self.count = 1;
        Ok(1)
    }

    /// Whether the last receive took what the socket had queued (see the module comment).
    fn drained(&self) -> bool {
        cfg!(target_os = "linux") && self.count < BATCH
    }

    /// The datagrams of the last receive, with their senders and notes (a sender the kernel did
    /// not report is skipped).
    pub fn datagrams(&self) -> impl Iterator<Item = (&[u8], SocketAddr, DatagramNotes)> + '_ {
        (0..self.count).filter_map(|i| {
            let got = &self.received;
            Some((&self.buffers[i][..got.lens[i]], got.from[i]?, got.notes[i]))
        })
    }
}

#[cfg(target_os = "linux")]
impl Received {
    /// One recvmmsg into `slices` (at most their number of datagrams); records each datagram's
    /// length, sender and notes; returns how many came, and whether a control message was cut
    /// (then the headers must be made anew, see [`DatagramBatch::recv_with`]).
    fn receive<'a>(
        &mut self,
        socket: &std::net::UdpSocket,
        headers: &'a mut Headers,
        slices: &'a mut [[std::io::IoSliceMut<'a>; 1]],
        flags: nix::sys::socket::MsgFlags,
    ) -> std::io::Result<(usize, bool)> {
        use nix::sys::socket::{recvmmsg, ControlMessageOwned, MsgFlags};
        use std::os::fd::AsRawFd;

        let received = recvmmsg(socket.as_raw_fd(), headers, slices.iter_mut(), flags, None)
            .map_err(std::io::Error::from)?;
        let (mut count, mut control_cut) = (0, false);
        for (i, message) in received.enumerate() {
            control_cut |= message.flags.contains(MsgFlags::MSG_CTRUNC);
            self.lens[i] = message.bytes.min(DATAGRAM_LEN);
            let mut dropped = self.kernel_drops;
            for cmsg in message.cmsgs().into_iter().flatten() {
                if let ControlMessageOwned::RxqOvfl(count) = cmsg {
                    dropped = count;
                }
            }
            self.notes[i] = DatagramNotes {
                truncated: message.flags.contains(MsgFlags::MSG_TRUNC),
                kernel_drops: u64::from(dropped.wrapping_sub(self.kernel_drops)),
            };
            self.kernel_drops = dropped;
            self.from[i] = message.address.and_then(|a| match a.as_sockaddr_in() {
                Some(v4) => Some(SocketAddr::from(*v4)),
                None => a.as_sockaddr_in6().map(|v6| SocketAddr::from(*v6)),
            });
            count = i + 1;
        }
        Ok((count, control_cut))
    }
}

/// Receives the next batch from the socket `ready` was given for, without waiting: `Ok(true)` if
/// the batch drained the socket (its readiness is cleared: await `readable` again before the next
/// call), `Ok(false)` if more may be queued; WouldBlock (nothing received, readiness cleared) or
/// another error otherwise. After an error the batch is empty.
pub fn receive(
    ready: &mut AsyncFdReadyGuard<'_, std::net::UdpSocket>,
    batch: &mut DatagramBatch,
) -> std::io::Result<bool> {
    batch.count = 0;
    match batch.recv(ready.get_inner()) {
        Ok(_) if batch.drained() => {
            ready.clear_ready();
            Ok(true)
        }
        Ok(_) => Ok(false),
        Err(e) => {
            if e.kind() == std::io::ErrorKind::WouldBlock {
                ready.clear_ready();
            }
            batch.count = 0;
            Err(e)
        }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use crate::link::DatagramSocket;

    /// Receives everything queued on `socket` now: (datagrams, kernel drops, truncated ones).
    async fn drain(socket: &DatagramSocket, batch: &mut DatagramBatch) -> (u64, u64, u64) {
        let (mut datagrams, mut drops, mut truncated) = (0, 0, 0);
        loop {
            let mut ready = socket.readable().await.expect("readable");
            let drained = receive(&mut ready, batch).expect("a receive");
            for (_, _, notes) in batch.datagrams() {
                datagrams += 1;
                drops += notes.kernel_drops;
                truncated += u64::from(notes.truncated);
            }
            if drained {
                return (datagrams, drops, truncated);
            }
        }
    }

    fn receiver(receive_buffer: usize) -> DatagramSocket {
        let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        nix::sys::socket::setsockopt(&socket, nix::sys::socket::sockopt::RcvBuf, &receive_buffer)
            .expect("SO_RCVBUF");
        enable_drop_counts(&socket).expect("SO_RXQ_OVFL");
        DatagramSocket::new(socket).expect("a registered socket")
    }

    #[tokio::test]
    async fn datagrams_the_kernel_dropped_on_a_full_socket_are_all_counted() {
        const SENT: u64 = 500;
        let socket = receiver(4096);
        let sender = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        let to = socket.local_addr().expect("bound");
        for i in 0..SENT {
            sender.send_to(&[i as u8; 200], to).expect("send");
        }
        let mut batch = DatagramBatch::new();
        let (received, reported, _) = drain(&socket, &mut batch).await;
        assert!(received > 0 && received < SENT, "{received} of {SENT} fit a 4 KB buffer");
        // The kernel stamps each datagram with the drops before it, so the ones after the last
        // queued datagram come with the next; the first of those finds no room for the count
        // (see `recv`), the one after it brings the running total.
        let mut reported_after = 0;
        for _ in 0..2 {
            sender.send_to(b"after", to).expect("send");
            let (one_more, reported, _) = drain(&socket, &mut batch).await;
            assert_eq!(one_more, 1);
            reported_after += reported;
        }
        assert_eq!(
            received + reported + reported_after,
            SENT,
            "every datagram received or counted"
        );
    }

    #[tokio::test]
    async fn a_datagram_longer_than_the_buffer_is_marked_truncated_and_kept_to_the_buffer() {
        let socket = receiver(1 << 20);
        let sender = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        let to = socket.local_addr().expect("bound");
        sender.send_to(&vec![1u8; DATAGRAM_LEN + 1], to).expect("send");
        sender.send_to(&vec![2u8; DATAGRAM_LEN], to).expect("send");
        let mut batch = DatagramBatch::new();
        let mut ready = socket.readable().await.expect("readable");
        receive(&mut ready, &mut batch).expect("a receive");
        let seen: Vec<(usize, u8, bool, u64)> = batch
            .datagrams()
            .map(|(bytes, _, notes)| (bytes.len(), bytes[0], notes.truncated, notes.kernel_drops))
            .collect();
        assert_eq!(seen, vec![(DATAGRAM_LEN, 1, true, 0), (DATAGRAM_LEN, 2, false, 0)]);
    }
}
