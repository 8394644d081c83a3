//! The UDP links' socket: registered with the runtime for readability only, as mavlink-router's
//! epoll loop registers its sockets (EPOLLIN, EPOLLOUT only while output waits).
//!
//! Why not `tokio::net::UdpSocket`: it registers every socket for reading and writing,
//! edge-triggered, and on Linux a UDP socket turns writable again each time a sent datagram's
//! buffer is freed, which on loopback is right after every send. Every forwarded frame then
//! woke the UDP thread once more for a writability nobody waited for: `strace` of the UDP thread
//! at 10k frames/s showed as many `epoll_wait` returns with only EPOLLOUT as with EPOLLIN.
//! Here sends go straight to the non-blocking socket; only a send that would block registers a
//! second handle of the socket (a `dup`) for writability, for as long as that send waits.

use std::io;
use std::net::SocketAddr;

use tokio::io::unix::{AsyncFd, AsyncFdReadyGuard};
use tokio::io::Interest;

/// A UDP socket whose sends never wait unless asked to; received either through the runtime
/// (registered for readability) or by a thread of its own that blocks in the receive
/// (`link::udp_receiver`, Linux).
#[derive(Debug)]
pub struct DatagramSocket {
    reader: Reader,
}

#[derive(Debug)]
enum Reader {
    /// Non-blocking, registered for readability with the runtime it was made on.
    Registered(AsyncFd<std::net::UdpSocket>),
    /// Blocking receives (with a timeout) on a thread of their own; sends pass MSG_DONTWAIT.
    #[cfg(target_os = "linux")]
    Blocking(std::net::UdpSocket),
}

impl DatagramSocket {
    /// Takes a socket to be received from through the runtime; call within that runtime.
    pub fn new(socket: std::net::UdpSocket) -> io::Result<Self> {
        socket.set_nonblocking(true)?;
        Ok(DatagramSocket { reader: Reader::Registered(register(socket, Interest::READABLE)?) })
    }

    /// Takes a socket a thread will receive from, blocking for at most `receive_timeout` per
    /// receive (so that it can look at the time and whether to stop).
    #[cfg(target_os = "linux")]
    pub fn blocking(
        socket: std::net::UdpSocket,
        receive_timeout: std::time::Duration,
    ) -> io::Result<Self> {
        socket.set_nonblocking(false)?;
        socket.set_read_timeout(Some(receive_timeout))?;
        Ok(DatagramSocket { reader: Reader::Blocking(socket) })
    }

    /// The socket itself: receives from it must not wait unless it is [`DatagramSocket::blocking`].
    pub fn socket(&self) -> &std::net::UdpSocket {
        match &self.reader {
            Reader::Registered(fd) => fd.get_ref(),
            #[cfg(target_os = "linux")]
            Reader::Blocking(socket) => socket,
        }
    }

    /// Whether a thread of its own receives from it ([`DatagramSocket::blocking`]).
    pub fn receives_on_thread(&self) -> bool {
        match &self.reader {
            Reader::Registered(_) => false,
            #[cfg(target_os = "linux")]
            Reader::Blocking(_) => true,
        }
    }

    /// Waits until the socket may be readable; the guard's `clear_ready` says it was drained.
    /// An error for a socket a thread receives from.
    pub async fn readable(&self) -> io::Result<AsyncFdReadyGuard<'_, std::net::UdpSocket>> {
        match &self.reader {
            Reader::Registered(fd) => fd.readable().await,
            #[cfg(target_os = "linux")]
            Reader::Blocking(_) => {
                Err(io::Error::other("this UDP socket is received from by a thread of its own"))
            }
        }
    }

    /// Sends without waiting (WouldBlock when the socket's send buffer is full).
    pub fn try_send_to(&self, datagram: &[u8], peer: SocketAddr) -> io::Result<usize> {
        send_now(self.socket(), datagram, peer)
    }

    /// Sends, waiting for room in the send buffer if there is none now.
    pub async fn send_to(&self, datagram: &[u8], peer: SocketAddr) -> io::Result<usize> {
        match self.try_send_to(datagram, peer) {
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                self.send_when_writable(datagram, peer).await
            }
            sent => sent,
        }
    }

    /// Waits for writability on a second handle of the socket, registered only while this send
    /// waits (dropped, it deregisters; the socket's own registration stays).
    async fn send_when_writable(&self, datagram: &[u8], peer: SocketAddr) -> io::Result<usize> {
        let writer = register(self.socket().try_clone()?, Interest::WRITABLE)?;
        loop {
            let mut ready = writer.writable().await?;
            match ready.try_io(|socket| send_now(socket.get_ref(), datagram, peer)) {
                Ok(sent) => return sent,
                Err(_would_block) => continue,
            }
        }
    }

    #[cfg(test)]
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket().local_addr()
    }
}

/// One send that does not wait, whatever the socket's blocking mode (MSG_DONTWAIT on Linux; the
/// sockets are non-blocking elsewhere).
fn send_now(socket: &std::net::UdpSocket, datagram: &[u8], peer: SocketAddr) -> io::Result<usize> {
    #[cfg(target_os = "linux")]
    {
        use nix::sys::socket::{sendto, MsgFlags, SockaddrStorage};
        use std::os::fd::AsRawFd;
        let flags = MsgFlags::MSG_DONTWAIT | MsgFlags::MSG_NOSIGNAL;
        sendto(socket.as_raw_fd(), datagram, &SockaddrStorage::from(peer), flags)
            .map_err(io::Error::from)
    }
    #[cfg(not(target_os = "linux"))]
    socket.send_to(datagram, peer)
}

/// Registers an owned socket with the current runtime for `interest`.
#[allow(unsafe_code)]
fn register(
    socket: std::net::UdpSocket,
    interest: Interest,
) -> io::Result<AsyncFd<std::net::UdpSocket>> {
    // SAFETY: a `std::net::UdpSocket` owns its descriptor: it is open until the socket is
    // dropped, and the `AsyncFd` owns the socket and hands out only shared references to it, so
    // nothing can close or replace the descriptor while it is registered.
    unsafe { AsyncFd::register_with_interest(socket, interest) }.map_err(|e| e.into_parts().1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const PATIENCE: Duration = Duration::from_secs(5);

    /// A registered socket and a plain peer socket (reads time out) with the peer's address.
    fn socket_and_peer() -> (DatagramSocket, std::net::UdpSocket, SocketAddr) {
        let socket = DatagramSocket::new(std::net::UdpSocket::bind("127.0.0.1:0").expect("bind"))
            .expect("registered");
        let peer = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        peer.set_read_timeout(Some(PATIENCE)).expect("timeout");
        let to = peer.local_addr().expect("bound");
        (socket, peer, to)
    }

    /// The wait for writability (what a send into a full buffer takes; loopback never fills a
    /// sender's buffer, so it is called directly) registers a second handle beside the socket's
    /// own, sends, and deregisters that handle without taking the socket's readability with it.
    #[tokio::test]
    async fn a_send_that_waits_for_room_arrives_and_the_socket_still_reads() {
        let (socket, peer, to) = socket_and_peer();
        for round in 0..3u8 {
            let sent = tokio::time::timeout(PATIENCE, socket.send_when_writable(&[round; 40], to))
                .await
                .expect("writable within 5 s")
                .expect("a send");
            assert_eq!(sent, 40);
            let mut buf = [0u8; 64];
            let (n, from) = peer.recv_from(&mut buf).expect("the datagram");
            assert_eq!((&buf[..n], from), (&[round; 40][..], socket.local_addr().expect("bound")));
            peer.send_to(&[round], socket.local_addr().expect("bound")).expect("reply");
            let mut ready = tokio::time::timeout(PATIENCE, socket.readable())
                .await
                .expect("readable within 5 s after the writer's handle was dropped")
                .expect("readable");
            let mut one = [0u8; 4];
            let got = ready.try_io(|s| s.get_ref().recv_from(&mut one)).expect("not WouldBlock");
            assert_eq!(got.expect("a receive").0, 1);
        }
    }

    #[tokio::test]
    async fn sends_that_do_not_block_go_straight_out() {
        let (socket, peer, to) = socket_and_peer();
        assert_eq!(socket.try_send_to(b"now", to).expect("sent"), 3);
        assert_eq!(socket.send_to(b"later", to).await.expect("sent"), 5);
        let mut buf = [0u8; 16];
        assert_eq!(peer.recv(&mut buf).expect("first"), 3);
        assert_eq!(peer.recv(&mut buf).expect("second"), 5);
    }
}
