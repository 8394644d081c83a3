//! The MAVLink router: a sans-IO core ([`RouterCore`]) that decides where every frame goes, and the
//! tokio task ([`Router`]) that feeds it bytes from the links and hands frames to the links.

mod counters;
mod dedup;
mod filter;
mod routing;
mod service;
#[cfg(test)]
mod tests;

pub use counters::LinkCounters;
pub use dedup::Dedup;
pub use filter::Filter;
pub use routing::{Decision, LinkId, LinkOptions, RouterCore, RouterOptions, Transmit, Verdict};
pub use service::{
    InternalLink, LinkReport, LinkSink, Outbound, RawFrame, Router, RouterClosed, RouterHandle,
    ServiceOptions, LINK_QUEUE_LEN,
};
