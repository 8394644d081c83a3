//! The run config (`propsonar run --config FILE.toml`): router options, the companion heartbeat
//! and the links. Every problem is reported as one line naming the file, the place and the cause.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::heartbeat::HeartbeatConfig;
use crate::link::{LinkConfig, LinkSpec, SpecError, DEFAULT_PEER_TIMEOUT};
use crate::{Filter, RouterOptions};

/// Seconds between two status lines unless configured.
pub const DEFAULT_STATUS_INTERVAL_S: f64 = 5.0;

/// Why a config cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("config{where_}: {message}")]
    Parse { where_: String, message: String },
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("config: {0}")]
    Invalid(String),
}

/// `[router]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RouterSection {
    /// De-duplication window in milliseconds; 0 = off.
    pub dedup_window_ms: u64,
    /// Forward frames with message ids outside the dialect (unchecked).
    pub forward_unknown: bool,
    /// Seconds between status lines; 0 = none.
    pub status_interval_s: f64,
    /// .tlog file every received frame is written to.
    pub tlog: Option<PathBuf>,
}

impl Default for RouterSection {
    fn default() -> Self {
        RouterSection {
            dedup_window_ms: 0,
            forward_unknown: true,
            status_interval_s: DEFAULT_STATUS_INTERVAL_S,
            tlog: None,
        }
    }
}

/// One `[[link]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    /// Same syntax as `--link`, e.g. `udp-server:0.0.0.0:14550`.
    pub spec: String,
    pub name: Option<String>,
    #[serde(default)]
    pub filter_in: Filter,
    #[serde(default)]
    pub filter_out: Filter,
    /// UDP server: seconds after which a silent peer is forgotten.
    pub peer_timeout_s: Option<f64>,
}

/// The whole file.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    #[serde(default)]
    pub router: RouterSection,
    #[serde(default)]
    pub heartbeat: HeartbeatConfig,
    #[serde(default, rename = "link")]
    pub links: Vec<LinkSection>,
}

/// A non-negative finite number of seconds, or a one-line complaint about `what`.
pub fn seconds(value: f64, what: &str) -> Result<Duration, ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(ConfigError::Invalid(format!(
            "{what} must be a non-negative number of seconds, got {value}"
        )))
    }
}

impl RunConfig {
    /// Parses TOML text; `origin` names it in errors (the file path).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: RunConfig = toml::from_str(text).map_err(|e| {
            let line =
                e.span().map(|span| text[..span.start.min(text.len())].lines().count().max(1));
            let where_ = match line {
                Some(line) => format!(" {origin} line {line}"),
                None => format!(" {origin}"),
            };
            // toml's own message can span lines (it quotes the source): keep the first.
            let message = e.message().lines().next().unwrap_or("invalid TOML").to_string();
            ConfigError::Parse { where_, message }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and parses a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    fn validate(&self) -> Result<(), ConfigError> {
        seconds(self.router.status_interval_s, "router.status_interval_s")?;
        if self.heartbeat.enabled && self.heartbeat.period().is_none() {
            return Err(ConfigError::Invalid(format!(
                "heartbeat.rate_hz must be a positive number, got {}",
                self.heartbeat.rate_hz
            )));
        }
        for link in &self.links {
            if let Some(timeout) = link.peer_timeout_s {
                seconds(timeout, "link.peer_timeout_s")?;
            }
        }
        Ok(())
    }

    /// Routing rules from `[router]`.
    pub fn router_options(&self) -> RouterOptions {
        RouterOptions {
            dedup_window: Duration::from_millis(self.router.dedup_window_ms),
            forward_unknown: self.router.forward_unknown,
        }
    }

    /// The `[[link]]`s as link configs (specs parsed).
    pub fn link_configs(&self) -> Result<Vec<LinkConfig>, ConfigError> {
        self.links
            .iter()
            .map(|section| {
                let spec: LinkSpec = section.spec.parse()?;
                let mut link = LinkConfig::new(spec);
                if let Some(name) = &section.name {
                    link.name = name.clone();
                }
                link.filter_in = section.filter_in.clone();
                link.filter_out = section.filter_out.clone();
                link.peer_timeout = match section.peer_timeout_s {
                    Some(s) => seconds(s, "link.peer_timeout_s")?,
                    None => DEFAULT_PEER_TIMEOUT,
                };
                Ok(link)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FULL: &str = r#"
[router]
dedup_window_ms = 200
forward_unknown = false
status_interval_s = 2
tlog = "flight.tlog"

[heartbeat]
system_id = 3
component_id = 196

[[link]]
spec = "serial:/dev/ttyACM0:921600"
name = "autopilot"

[[link]]
spec = "udp-server:0.0.0.0:14550"
peer_timeout_s = 30
[link.filter_out]
block_msg_ids = [132]
"#;

    #[test]
    fn full_config_parses() {
        let config = RunConfig::from_toml(FULL, "test.toml").expect("valid config");
        assert_eq!(config.router_options().dedup_window, Duration::from_millis(200));
        assert!(!config.router.forward_unknown);
        assert_eq!((config.heartbeat.system_id, config.heartbeat.component_id), (3, 196));
        assert!(config.heartbeat.enabled);
        let links = config.link_configs().expect("valid links");
        assert_eq!(links.len(), 2);
        assert_eq!(links[0].name, "autopilot");
        assert_eq!(links[1].name, "udp-server:0.0.0.0:14550");
        assert_eq!(links[1].peer_timeout, Duration::from_secs(30));
        assert_eq!(links[1].filter_out.block_msg_ids, vec![132]);
    }

    #[test]
    fn empty_config_means_defaults() {
        let config = RunConfig::from_toml("", "empty.toml").expect("empty is valid");
        assert_eq!(config, RunConfig::default());
        assert!(config.heartbeat.enabled);
        assert_eq!(config.heartbeat.component_id, crate::heartbeat::ONBOARD_COMPUTER_COMPID);
    }

    #[test]
    fn errors_are_one_line_and_say_where() {
        let cases = [
            ("[router]\ndedup_window_ms = \"x\"\n", "c.toml line 2"),
            ("[rooter]\n", "unknown field `rooter`"),
            ("[[link]]\nspec = \"udp-server:nowhere\"\n", "`nowhere` is not HOST:PORT"),
            ("[heartbeat]\nrate_hz = 0\n", "heartbeat.rate_hz must be a positive number"),
            (
                "[[link]]\nspec = \"tcp-server:0.0.0.0:5760\"\npeer_timeout_s = -1\n",
                "link.peer_timeout_s",
            ),
        ];
        for (text, expected) in cases {
            let err =
                RunConfig::from_toml(text, "c.toml").and_then(|c| c.link_configs().map(|_| c));
            let message = err.expect_err(text).to_string();
            assert!(message.contains(expected), "{message:?} should contain {expected:?}");
            assert!(!message.contains('\n'), "{message:?} is not one line");
        }
    }
}
