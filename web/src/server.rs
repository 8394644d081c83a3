//! The HTTP side of the web view: `GET /` is the embedded page, `GET /state` the latest update of
//! each kind as a JSON array, `GET /ws` a websocket (RFC 6455, server-to-client text frames only)
//! fed from the [`Hub`]. Hand-written on tokio: one request per connection, headers bounded,
//! a stalled browser only ever blocks its own task.

use std::net::SocketAddr;
use std::time::Duration;

use sha1::{Digest, Sha1};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::broadcast::error::RecvError;
use tokio::task::JoinHandle;

use crate::hub::Hub;

/// The page (self-contained: its script and style are inline).
pub const PAGE_HTML: &str = include_str!("page.html");
/// Longest request head accepted.
const MAX_REQUEST_BYTES: usize = 8 * 1024;
/// A client must send its request head within this.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(5);
/// RFC 6455 section 1.3.
const WEBSOCKET_GUID: &str = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11";

/// Binds the web view's address (the caller decides what a failure means: bad input, exit 2).
pub async fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    TcpListener::bind(addr).await
}

/// Serves the page and the websocket on `listener` until the task is aborted.
pub fn serve(listener: TcpListener, hub: Hub) -> JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            match listener.accept().await {
                Ok((stream, peer)) => {
                    let hub = hub.clone();
                    tokio::spawn(async move {
                        if let Err(e) = connection(stream, hub).await {
                            tracing::debug!(%peer, "web view connection: {e}");
                        }
                    });
                }
                Err(e) => {
                    tracing::warn!("web view: accept failed: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    })
}

/// What the request head asked for.
#[derive(Debug, PartialEq, Eq)]
struct Request {
    path: String,
    websocket_key: Option<String>,
}

/// Parses a request head (up to the blank line); None if it is not a GET this server knows.
fn parse_request(head: &str) -> Option<Request> {
    let mut lines = head.split("\r\n");
    let mut first = lines.next()?.split(' ');
    if first.next()? != "GET" {
        return None;
    }
    let path = first.next()?.split('?').next()?.to_string();
    let mut upgrade = false;
    let mut key = None;
    for line in lines {
        let Some((name, value)) = line.split_once(':') else { continue };
        let value = value.trim();
        match name.trim().to_ascii_lowercase().as_str() {
            "upgrade" => upgrade = value.eq_ignore_ascii_case("websocket"),
            "sec-websocket-key" => key = Some(value.to_string()),
            _ => {}
        }
    }
    Some(Request { path, websocket_key: key.filter(|_| upgrade) })
}

/// Sec-WebSocket-Accept for a client's key.
fn accept_key(key: &str) -> String {
    let mut sha = Sha1::new();
    sha.update(key.as_bytes());
    sha.update(WEBSOCKET_GUID.as_bytes());
    base64(&sha.finalize())
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[(n >> shift) as usize & 63]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A websocket frame header + payload: FIN, `opcode`, unmasked (server to client).
fn ws_frame(opcode: u8, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 10);
    out.push(0x80 | opcode);
    match payload.len() {
        n if n < 126 => out.push(n as u8),
        n if n <= usize::from(u16::MAX) => {
            out.push(126);
            out.extend_from_slice(&(n as u16).to_be_bytes());
        }
        n => {
            out.push(127);
            out.extend_from_slice(&(n as u64).to_be_bytes());
        }
    }
    out.extend_from_slice(payload);
    out
}

const OPCODE_TEXT: u8 = 0x1;
const OPCODE_CLOSE: u8 = 0x8;

async fn read_head(stream: &mut TcpStream) -> std::io::Result<Option<String>> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    while !buf.windows(4).any(|w| w == b"\r\n\r\n") {
        if buf.len() > MAX_REQUEST_BYTES {
            return Ok(None);
        }
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Ok(None);
        }
        buf.extend_from_slice(&chunk[..n]);
    }
    Ok(Some(String::from_utf8_lossy(&buf).into_owned()))
}

async fn respond(
    stream: &mut TcpStream,
    status: &str,
    kind: &str,
    body: &[u8],
) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await?;
    stream.write_all(body).await?;
    stream.shutdown().await
}

async fn connection(mut stream: TcpStream, hub: Hub) -> std::io::Result<()> {
    let head = match tokio::time::timeout(REQUEST_TIMEOUT, read_head(&mut stream)).await {
        Ok(head) => head?,
        Err(_) => return Ok(()),
    };
    let Some(request) = head.as_deref().and_then(parse_request) else {
        return respond(&mut stream, "400 Bad Request", "text/plain", b"bad request\n").await;
    };
    match (request.path.as_str(), request.websocket_key) {
        ("/ws", Some(key)) => websocket(stream, hub, &key).await,
        ("/" | "/index.html", _) => {
            respond(&mut stream, "200 OK", "text/html; charset=utf-8", PAGE_HTML.as_bytes()).await
        }
        ("/state", _) => {
            let body = format!("[{}]", hub.snapshot().join(","));
            respond(&mut stream, "200 OK", "application/json", body.as_bytes()).await
        }
        _ => respond(&mut stream, "404 Not Found", "text/plain", b"not found\n").await,
    }
}

async fn websocket(stream: TcpStream, hub: Hub, key: &str) -> std::io::Result<()> {
    let (mut rx_half, mut tx_half) = stream.into_split();
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {}\r\n\r\n",
        accept_key(key)
    );
    tx_half.write_all(head.as_bytes()).await?;
    let mut updates = hub.subscribe();
    for json in hub.snapshot() {
        tx_half.write_all(&ws_frame(OPCODE_TEXT, json.as_bytes())).await?;
    }
    let mut inbound = [0u8; 512];
    loop {
        tokio::select! {
            update = updates.recv() => match update {
                Ok(json) => tx_half.write_all(&ws_frame(OPCODE_TEXT, json.as_bytes())).await?,
                Err(RecvError::Lagged(n)) => hub.count_lagged(n),
                Err(RecvError::Closed) => break,
            },
            // The page sends nothing but a close; any read end (EOF, close frame) ends this page.
            read = rx_half.read(&mut inbound) => match read {
                Ok(0) | Err(_) => break,
                Ok(n) if inbound[..n].first().is_some_and(|b| b & 0x0f == OPCODE_CLOSE) => {
                    let _ = tx_half.write_all(&ws_frame(OPCODE_CLOSE, &[])).await;
                    break;
                }
                Ok(_) => {}
            },
        }
    }
    Ok(())
}

/// The address a page is served at, for logs: `http://ADDR/`.
pub fn page_url(addr: SocketAddr) -> String {
    format!("http://{addr}/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_accept_key_is_rfc_6455s_example() {
        assert_eq!(accept_key("dGhlIHNhbXBsZSBub25jZQ=="), "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
    }

    #[test]
    fn requests_are_routed_by_path_and_upgrade() {
        let ws = "GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: abc\r\n\r\n";
        assert_eq!(
            parse_request(ws),
            Some(Request { path: "/ws".into(), websocket_key: Some("abc".into()) })
        );
        let plain = "GET /?x=1 HTTP/1.1\r\nSec-WebSocket-Key: abc\r\n\r\n";
        assert_eq!(parse_request(plain), Some(Request { path: "/".into(), websocket_key: None }));
        assert_eq!(parse_request("POST / HTTP/1.1\r\n\r\n"), None);
        assert_eq!(parse_request(""), None);
    }

    #[test]
    fn frames_carry_their_length_in_the_right_width() {
        assert_eq!(ws_frame(OPCODE_TEXT, b"hi"), [0x81, 2, b'h', b'i']);
        let mid = ws_frame(OPCODE_TEXT, &[0; 300]);
        assert_eq!(&mid[..4], &[0x81, 126, 1, 44]);
        let big = ws_frame(OPCODE_TEXT, &[0; 70_000]);
        assert_eq!(&big[..2], &[0x81, 127]);
        assert_eq!(big.len(), 70_000 + 10);
    }

    #[tokio::test]
    async fn a_page_gets_the_snapshot_then_live_updates_over_the_socket() {
        let hub = Hub::new();
        hub.publish(&crate::Update::Controller { state: "hold".into(), target_m: Some(0.3) });
        let listener = bind("127.0.0.1:0".parse().expect("addr")).await.expect("bind");
        let addr = listener.local_addr().expect("addr");
        let server = serve(listener, hub.clone());
        let mut s = TcpStream::connect(addr).await.expect("connect");
        s.write_all(b"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n")
            .await
            .expect("write");
        let mut got = Vec::new();
        let mut buf = [0u8; 4096];
        while !String::from_utf8_lossy(&got).contains("\"hold\"") {
            let n = s.read(&mut buf).await.expect("read");
            assert!(n > 0, "closed early: {}", String::from_utf8_lossy(&got));
            got.extend_from_slice(&buf[..n]);
        }
        let text = String::from_utf8_lossy(&got).into_owned();
        assert!(text.starts_with("HTTP/1.1 101"), "{text}");
        assert!(text.contains("s3pPLMBiTxaQ9kYGzzhZRbK+xOo="), "{text}");
        // the socket is subscribed before the snapshot goes out: a later update arrives too
        hub.publish(&crate::Update::Links { links: vec![] });
        got.clear();
        while !String::from_utf8_lossy(&got).contains("\"links\"") {
            let n = s.read(&mut buf).await.expect("read");
            assert!(n > 0);
            got.extend_from_slice(&buf[..n]);
        }
        server.abort();
    }
}
