//! The `propsonar` command line: one module per subcommand, and the error type that maps to exit codes.
//!
//! Contract (DESIGN.md): exit 0 on success, 2 on bad usage or bad input with a one-line error naming
//! the problem, 1 on a runtime failure.

pub mod demo;
pub mod estimate;
pub mod eval;
pub mod mission;
pub mod run;
pub mod simulate;
pub mod sitl;

use propsonar_router::link::LinkSpec;
use std::process::ExitCode;

/// What a subcommand can fail with; decides the exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad usage or bad input (file, config, link spec): exit code 2.
    #[error("{0:#}")]
    Input(anyhow::Error),
    /// Anything else that went wrong while running: exit code 1.
    #[error("{0:#}")]
    Runtime(anyhow::Error),
}

impl CliError {
    /// Bad input, with a message naming the problem.
    pub fn input(msg: impl std::fmt::Display) -> Self {
        CliError::Input(anyhow::anyhow!("{msg}"))
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Input(_) => ExitCode::from(2),
            CliError::Runtime(_) => ExitCode::from(1),
        }
    }
}

/// Extension to tag any error as bad input (exit 2) with context.
pub trait InputContext<T> {
    /// Wraps the error as [`CliError::Input`], prefixed with `what`.
    fn input_context(self, what: impl std::fmt::Display) -> Result<T, CliError>;
}

impl<T, E: Into<anyhow::Error>> InputContext<T> for Result<T, E> {
    fn input_context(self, what: impl std::fmt::Display) -> Result<T, CliError> {
        self.map_err(|e| CliError::Input(e.into().context(what.to_string())))
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Runtime(e)
    }
}

/// The `--link SPEC` arguments, parsed; the error names the flag (exit code 2).
pub(crate) fn parse_links(links: &[String]) -> Result<Vec<LinkSpec>, CliError> {
    links.iter().map(|s| s.parse::<LinkSpec>()).collect::<Result<_, _>>().input_context("--link")
}

/// Starts a router over `specs` (no status line, no tlog) and attaches one internal link named
/// `name`: the start-up shared by `propsonar mission` and `propsonar sitl`. A link that cannot
/// start is bad input (exit 2).
pub(crate) async fn router_with_internal_link(
    specs: Vec<LinkSpec>,
    name: &str,
) -> Result<(propsonar_router::Router, propsonar_router::InternalLink), CliError> {
    use propsonar_router::{Router, RouterOptions, ServiceOptions};
    let router = Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: std::time::Duration::ZERO,
        tlog: None,
    });
    for spec in specs {
        propsonar_router::link::start(
            propsonar_router::link::LinkConfig::new(spec),
            router.handle(),
        )
        .await
        .map_err(|e| CliError::Input(e.into()))?;
    }
    let internal = router.add_internal_link(name).await.map_err(|e| CliError::Runtime(e.into()))?;
    Ok((router, internal))
}
