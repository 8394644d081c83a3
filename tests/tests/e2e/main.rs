//! End-to-end tests across crates, one binary made of modules (one module per topic).

mod router_internal;
mod router_udp;
mod wall_hold_udp;
