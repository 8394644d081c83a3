//! Links: tokio tasks that only move bytes between a device or socket and the router. Serial,
//! UDP (server, client) and TCP (server, client); the in-process link lives in `router`.

mod backoff;
mod batch;
mod datagram_socket;
mod serial;
mod spec;
mod stream;
mod tcp;
#[cfg(test)]
mod tests;
mod udp;
#[cfg(target_os = "linux")]
mod udp_receiver;

use std::io;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::task::JoinHandle;

pub use backoff::Backoff;
pub use spec::{LinkSpec, SpecError};
pub use udp::MAX_UDP_PEERS;

use crate::signing::LinkSigning;
use crate::trust::LinkTrust;
use crate::{Filter, LinkOptions, RouterHandle};
pub use datagram_socket::DatagramSocket;

/// A UDP server forgets a peer not heard for this long (several missed 1 Hz heartbeats).
pub const DEFAULT_PEER_TIMEOUT: Duration = Duration::from_secs(10);

/// Everything needed to open one link.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    pub spec: LinkSpec,
    /// Name in logs; defaults to the spec.
    pub name: String,
    pub filter_in: Filter,
    pub filter_out: Filter,
    /// UDP server only: when a silent peer is dropped.
    pub peer_timeout: Duration,
    /// MAVLink 2 signing on this link (`None` = off).
    pub signing: Option<LinkSigning>,
    /// Ground-station command rules.
    pub trust: LinkTrust,
}

impl LinkConfig {
    /// A link with no filters, named after its spec.
    pub fn new(spec: LinkSpec) -> Self {
        LinkConfig {
            name: spec.to_string(),
            spec,
            filter_in: Filter::default(),
            filter_out: Filter::default(),
            peer_timeout: DEFAULT_PEER_TIMEOUT,
            signing: None,
            trust: LinkTrust::default(),
        }
    }

    fn options(&self) -> LinkOptions {
        LinkOptions {
            name: self.name.clone(),
            local: false,
            filter_in: self.filter_in.clone(),
            filter_out: self.filter_out.clone(),
            signing: self.signing.clone(),
            trust: self.trust.clone(),
        }
    }
}

/// A UDP socket bound to `bind`, with the kernel's drop counts on (SO_RXQ_OVFL, Linux): received
/// from by a thread of its own where the router has its UDP thread (Linux; see
/// [`udp_receiver`]), registered with `runtime` otherwise.
fn udp_socket(
    bind: SocketAddr,
    runtime: &tokio::runtime::Handle,
    router: &RouterHandle,
) -> io::Result<DatagramSocket> {
    // A UDP bind does not block: no need to hand it to a blocking thread.
    let socket = std::net::UdpSocket::bind(bind)?;
    batch::enable_drop_counts(&socket)?;
    #[cfg(target_os = "linux")]
    if router.has_datagram_thread() {
        return DatagramSocket::blocking(socket, udp_receiver::RECEIVE_TIMEOUT);
    }
    let _ = router;
    let _entered = runtime.enter();
    DatagramSocket::new(socket)
}

/// Opens what must exist at start (server sockets: a port in use is an error now, not later) and
/// spawns the link task. Serial ports and TCP clients may be absent at start: they keep retrying.
pub async fn start(config: LinkConfig, router: RouterHandle) -> io::Result<JoinHandle<()>> {
    let options = config.options();
    let with_context = |e: io::Error, what: &str| {
        io::Error::new(e.kind(), format!("link `{}`: {what}: {e}", config.name))
    };
    let task = match config.spec {
        LinkSpec::Serial { device, baud } => {
            tokio::spawn(serial::run(device, baud, options, router))
        }
        LinkSpec::UdpServer { bind } => {
            let runtime = router.datagram_runtime();
            let socket =
                udp_socket(bind, &runtime, &router).map_err(|e| with_context(e, "cannot bind"))?;
            let peer_timeout = config.peer_timeout;
            let socket = Arc::new(socket);
            #[cfg(target_os = "linux")]
            if socket.receives_on_thread() {
                let server =
                    udp::start_server_receiving_on_thread(socket, options, peer_timeout, router)
                        .map_err(|e| with_context(e, "no receive thread"))?;
                return Ok(runtime.spawn(server));
            }
            runtime.spawn(udp::run_server(socket, options, peer_timeout, router))
        }
        LinkSpec::UdpClient { remote } => {
            let any: SocketAddr = if remote.is_ipv4() {
                (Ipv4Addr::UNSPECIFIED, 0).into()
            } else {
                (Ipv6Addr::UNSPECIFIED, 0).into()
            };
            let runtime = router.datagram_runtime();
            let socket =
                udp_socket(any, &runtime, &router).map_err(|e| with_context(e, "cannot bind"))?;
            match udp::attach_client(Arc::new(socket), remote, options, router).await {
                Some(client) => runtime.spawn(client),
                None => tokio::spawn(async {}), // the router has stopped: nothing to run
            }
        }
        LinkSpec::TcpServer { bind } => {
            let listener =
                TcpListener::bind(bind).await.map_err(|e| with_context(e, "cannot listen"))?;
            tokio::spawn(tcp::run_server(listener, options, router))
        }
        LinkSpec::TcpClient { remote } => tokio::spawn(tcp::run_client(remote, options, router)),
    };
    Ok(task)
}
