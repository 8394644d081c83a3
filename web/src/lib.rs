//! propsonar-web: the live web view of a running sensor or companion. One self-contained HTML page
//! embedded in the binary (no build step) gets distance, quality, target, a scrolling delay-time
//! heatmap with the estimates on it, link counters and controller state over a websocket.
//! Publishers never wait (`Hub`); `server` is a minimal HTTP + websocket server on tokio; `tap`
//! feeds the hub from MAVLink frames on a router link.

pub mod hub;
pub mod server;
pub mod tap;

pub use hub::{row_levels, Hub, LinkRow, Update};
pub use server::{bind, page_url, serve, PAGE_HTML};
