//! TCP links: a client that reconnects whenever the connection drops, and a server that takes any
//! number of clients, each its own routing link.

use std::net::SocketAddr;

use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;

use super::stream::{pump, run_reconnecting, StreamEnd};
use crate::{LinkOptions, LinkSink, RouterHandle, LINK_QUEUE_LEN};

/// Runs the client link until the router stops, reconnecting whenever the connection drops.
pub async fn run_client(remote: SocketAddr, options: LinkOptions, router: RouterHandle) {
    run_reconnecting(format!("tcp connection to {remote}"), options, router, || async move {
        let stream = TcpStream::connect(remote).await?;
        // MAVLink frames are small and latency matters more than segment count.
        stream.set_nodelay(true)?;
        Ok(stream)
    })
    .await;
}

/// Runs the server on a bound listener until the router stops.
pub async fn run_server(listener: TcpListener, options: LinkOptions, router: RouterHandle) {
    loop {
        let (stream, peer) = match listener.accept().await {
            Ok(accepted) => accepted,
            Err(e) => {
                // Out of file descriptors and the like: wait a little, keep serving.
                tracing::warn!(link = %options.name, "tcp accept failed: {e}");
                tokio::time::sleep(super::backoff::FIRST_RETRY).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let client_options =
            LinkOptions { name: format!("{}/{peer}", options.name), ..options.clone() };
        let router = router.clone();
        tokio::spawn(async move {
            let (tx, mut outbound) = mpsc::channel(LINK_QUEUE_LEN);
            let name = client_options.name.clone();
            let Ok(input) = router.attach(client_options, LinkSink::Frames(tx)).await else {
                return;
            };
            let link = input.link();
            let end = pump(stream, &input, &mut outbound).await;
            if let StreamEnd::Failed(e) = end {
                tracing::info!(link = %name, "tcp client gone ({e})");
            }
            router.detach(link).await;
        });
    }
}
