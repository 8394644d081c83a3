//! The one load generator both routers are measured with: a sender thread that offers frames at a
//! paced rate (or as fast as it can) with sendmmsg, and a receiver that takes them with recvmmsg
//! and stamps each batch on arrival. Each frame is a MAVLink 2 SYSTEM_TIME whose time_unix_usec
//! carries its send time (ns since the bench started) and time_boot_ms its run and counter.

use std::io::{IoSlice, IoSliceMut};
use std::net::{SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::thread;
use std::time::{Duration, Instant};

use nix::sys::socket::{recvmmsg, sendmmsg, ControlMessage, MsgFlags, MultiHeaders, SockaddrIn};
use propsonar_dialect::frame::{encode, MAX_FRAME_LEN};
use propsonar_dialect::mavlink_core::{MavHeader, MavlinkVersion};
use propsonar_dialect::propsonar::SYSTEM_TIME_DATA;
use propsonar_dialect::MavMessage;

/// Frames per sendmmsg / recvmmsg call at most.
const BATCH: usize = 64;
/// Receive buffer per datagram (the frames are 24 bytes).
const DATAGRAM_LEN: usize = 512;
/// Frames counted from this one on (sockets, queues and caches warm).
pub const WARMUP_FRAMES: u32 = 500;
/// The receiver stops after this long without a frame.
pub const IDLE_END: Duration = Duration::from_millis(500);
/// Counter bits of time_boot_ms; the bits above are the run number.
const COUNTER_BITS: u32 = 24;

/// Sender of the measured frames (the sensor's ids).
const SENDER: (u8, u8) = (1, 158);
/// The receiver's ids for its hello frames (a ground station).
const RECEIVER: (u8, u8) = (255, 190);

/// SYSTEM_TIME frame from `ids` carrying `stamp` (send time, ns) and `tag` (run, counter).
fn frame(ids: (u8, u8), tag: u32, stamp: u64) -> Vec<u8> {
    let message =
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: stamp, time_boot_ms: tag });
    let header =
        MavHeader { system_id: u32::from(ids.0), component_id: ids.1, sequence: tag as u8 };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("SYSTEM_TIME encodes");
    buf[..len].to_vec()
}

/// (tag, send time ns) back out of a received SYSTEM_TIME frame (payload offsets 8 and 0).
fn stamp_of(datagram: &[u8]) -> Option<(u32, u64)> {
    let payload = datagram.get(10..datagram.len().checked_sub(2)?)?;
    let mut padded = [0u8; 12];
    padded[..payload.len().min(12)].copy_from_slice(&payload[..payload.len().min(12)]);
    let stamp = u64::from_le_bytes(padded[..8].try_into().ok()?);
    let tag = u32::from_le_bytes(padded[8..12].try_into().ok()?);
    Some((tag, stamp))
}

fn v4(addr: SocketAddr) -> SockaddrIn {
    match addr {
        SocketAddr::V4(v4) => SockaddrIn::from(v4),
        SocketAddr::V6(_) => SockaddrIn::from(SocketAddrV4::new([127, 0, 0, 1].into(), 0)),
    }
}

/// Sends `frames` to `to` in one sendmmsg; returns how many the kernel took.
fn send_batch(
    socket: &UdpSocket,
    headers: &mut MultiHeaders<SockaddrIn>,
    frames: &[Vec<u8>],
    to: SockaddrIn,
) -> usize {
    let slices: Vec<[IoSlice<'_>; 1]> = frames.iter().map(|f| [IoSlice::new(f)]).collect();
    let addresses = vec![Some(to); frames.len()];
    let none: [ControlMessage<'_>; 0] = [];
    sendmmsg(socket.as_raw_fd(), headers, &slices, &addresses, none, MsgFlags::empty())
        .map_or(0, |sent| sent.count())
}

/// What one run offers: `count` frames of run `run`, at `rate_hz` (None = as fast as possible).
#[derive(Debug, Clone, Copy)]
pub struct Offer {
    pub run: u32,
    pub count: u32,
    pub rate_hz: Option<u32>,
}

/// Sends the offer to `to`; frames due at the same moment go out in one sendmmsg.
pub fn send(socket: &UdpSocket, to: SocketAddr, offer: Offer, epoch: Instant) {
    let to = v4(to);
    let mut headers = MultiHeaders::<SockaddrIn>::preallocate(BATCH, None);
    let start = Instant::now();
    let mut next = 0u32;
    while next < offer.count {
        let due = match offer.rate_hz {
            Some(rate) => {
                let elapsed = start.elapsed().as_secs_f64();
                ((elapsed * f64::from(rate)) as u32 + 1).min(offer.count)
            }
            None => offer.count,
        };
        if due <= next {
            let rate = offer.rate_hz.unwrap_or(1);
            let at = start + Duration::from_secs_f64(f64::from(next) / f64::from(rate));
            let left = at.saturating_duration_since(Instant::now());
            if left > Duration::from_micros(200) {
                thread::sleep(left - Duration::from_micros(100));
            } else {
                thread::yield_now();
            }
            continue;
        }
        let take = (due - next).min(BATCH as u32);
        let stamp = epoch.elapsed().as_nanos() as u64;
        let frames: Vec<Vec<u8>> =
            (next..next + take).map(|i| frame(SENDER, tag(offer.run, i), stamp)).collect();
        // A full socket buffer at saturation is part of what is measured: count them as offered.
        let _ = send_batch(socket, &mut headers, &frames, to);
        next += take;
    }
}

fn tag(run: u32, counter: u32) -> u32 {
    (run << COUNTER_BITS) | counter
}

/// What the receiver saw of one run.
#[derive(Debug, Default)]
pub struct Received {
    pub frames: u32,
    pub latencies_ns: Vec<u64>,
    pub first_to_last: Duration,
}

/// Receives frames of run `run` on `socket` until it has been idle for [`IDLE_END`]; latencies
/// and counts only from [`WARMUP_FRAMES`] on.
pub fn receive(socket: &UdpSocket, run: u32, epoch: Instant) -> Received {
    socket.set_read_timeout(Some(IDLE_END)).expect("set timeout");
    let mut headers = MultiHeaders::<SockaddrIn>::preallocate(BATCH, None);
    let mut buffers = vec![[0u8; DATAGRAM_LEN]; BATCH];
    let mut received = Received::default();
    let (mut first, mut last) = (None, None);
    loop {
        let lengths: Vec<usize> = {
            let mut slices: Vec<[IoSliceMut<'_>; 1]> =
                buffers.iter_mut().map(|b| [IoSliceMut::new(&mut b[..])]).collect();
            let flags = MsgFlags::MSG_WAITFORONE;
            match recvmmsg(socket.as_raw_fd(), &mut headers, slices.iter_mut(), flags, None) {
                Ok(batch) => batch.map(|m| m.bytes).collect(),
                Err(_) => break,
            }
        };
        let now_ns = epoch.elapsed().as_nanos() as u64;
        for (buffer, &len) in buffers.iter().zip(&lengths) {
            let Some((tag, stamp)) = stamp_of(&buffer[..len]) else { continue };
            if tag >> COUNTER_BITS != run || tag & ((1 << COUNTER_BITS) - 1) < WARMUP_FRAMES {
                continue;
            }
            received.frames += 1;
            first.get_or_insert(now_ns);
            last = Some(now_ns);
            received.latencies_ns.push(now_ns.saturating_sub(stamp));
        }
    }
    received.first_to_last = Duration::from_nanos(last.unwrap_or(0) - first.unwrap_or(0));
    received
}

/// Makes `receiver` a known peer of the router's `out` endpoint and waits until frames sent to
/// `into` come out to it (at most `patience`); false if they never do.
pub fn connect(
    sender: &UdpSocket,
    into: SocketAddr,
    receiver: &UdpSocket,
    out: SocketAddr,
    patience: Duration,
) -> bool {
    receiver.set_read_timeout(Some(Duration::from_millis(50))).expect("set timeout");
    let start = Instant::now();
    let mut buf = [0u8; DATAGRAM_LEN];
    while start.elapsed() < patience {
        let _ = receiver.send_to(&frame(RECEIVER, u32::MAX, 0), out);
        let _ = sender.send_to(&frame(SENDER, u32::MAX, 0), into);
        if receiver.recv(&mut buf).is_ok() {
            // Drain what else is on its way.
            while receiver.recv(&mut buf).is_ok() {}
            return true;
        }
    }
    false
}
