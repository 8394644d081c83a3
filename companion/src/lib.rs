//! propsonar companion library: everything behind the `propsonar` binary.
//!
//! Sans-IO cores (router table, wall-hold controller, mission runner) live in their own modules and
//! are driven by thin tokio edges; `cli` holds one module per subcommand.

pub mod cli;
pub mod config;
pub mod control;
pub mod demo;
pub mod eval;
pub mod heartbeat;
pub mod link;
pub mod mavframe;
pub mod mission;
pub mod plot;
pub mod router;
pub mod sitl;
pub mod tlog;
