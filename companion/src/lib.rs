//! The `propsonar` binary's library half: one module per subcommand in `cli`, each of which only
//! parses, wires the crates below (router, control, autopilot, sitl, eval) and prints.

pub mod cli;
