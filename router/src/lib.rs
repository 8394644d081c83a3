//! propsonar-router: a MAVLink router. The sans-IO core ([`RouterCore`]) decides where every frame
//! goes from bytes and timestamps alone; with the `tokio` feature, the [`Router`] task, the links
//! (serial, UDP, TCP), the companion heartbeat, the run config and the real-time node driver.

pub mod mavframe;
pub mod node;
pub mod tlog;

mod counters;
mod dedup;
mod filter;
mod routing;
pub mod signing;
#[cfg(test)]
mod tests;
pub mod trust;

#[cfg(feature = "tokio")]
pub mod clock;
#[cfg(feature = "tokio")]
pub mod config;
#[cfg(feature = "tokio")]
pub mod datagram_thread;
#[cfg(feature = "tokio")]
pub mod heartbeat;
#[cfg(feature = "tokio")]
pub mod link;
#[cfg(feature = "tokio")]
mod service;
#[cfg(all(test, feature = "tokio"))]
mod service_tests;

pub use counters::LinkCounters;
pub use dedup::Dedup;
pub use filter::Filter;
pub use routing::{
    Decision, LinkId, LinkOptions, RouterCore, RouterOptions, Transmit, Verdict, ROUTER_ITSELF,
};
#[cfg(feature = "tokio")]
pub use service::{
    DatagramNotes, InternalLink, LinkInput, LinkReport, LinkSink, Outbound, RawFrame, Router,
    RouterClosed, RouterHandle, ServiceOptions, LINK_INPUT_QUEUE_LEN, LINK_QUEUE_LEN,
};
