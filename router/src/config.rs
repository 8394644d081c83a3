//! The run config (`propsonar run --config FILE.toml`): router options, the companion heartbeat
//! and the links. Every problem is reported as one line naming the file, the place and the cause.

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use propsonar_dialect::signing::{timestamp_from_unix, SigningKey};
use serde::Deserialize;

use crate::heartbeat::HeartbeatConfig;
use crate::link::{LinkConfig, LinkSpec, SpecError, DEFAULT_PEER_TIMEOUT};
use crate::signing::{LinkSigning, SigningMode};
use crate::trust::{LinkTrust, TrustOptions, DEFAULT_TAKEOVER_AFTER, DEFAULT_WARN_INTERVAL};
use crate::{Filter, RouterOptions};

/// Seconds between two status lines unless configured.
pub const DEFAULT_STATUS_INTERVAL_S: f64 = 5.0;

/// Accepted ranges of every number of the run config and the `propsonar run` flags: outside them
/// a value is a one-line error, never a `Duration`/`Instant` overflow or a flood.
pub mod limits {
    use std::ops::RangeInclusive;

    /// `--duration-s`: a millisecond up to a year.
    pub const DURATION_S: RangeInclusive<f64> = 0.001..=365.0 * 24.0 * 3600.0;
    /// `router.status_interval_s` / `--status-interval-s` (0 = no status line): up to a day.
    pub const STATUS_INTERVAL_S: RangeInclusive<f64> = 0.1..=24.0 * 3600.0;
    /// `link.peer_timeout_s`: up to a day.
    pub const PEER_TIMEOUT_S: RangeInclusive<f64> = 0.1..=24.0 * 3600.0;
    /// `heartbeat.rate_hz`: MAVLink asks for 1 Hz; beyond 50 Hz it is a flood, not a heartbeat.
    pub const HEARTBEAT_RATE_HZ: RangeInclusive<f64> = 0.1..=50.0;
    /// `router.dedup_window_ms` / `--dedup-ms` (0 = off): up to a minute.
    pub const DEDUP_WINDOW_MS: RangeInclusive<u64> = 0..=60_000;
    /// `router.trust.takeover_after_s`, `router.trust.warn_interval_s`: up to a day.
    pub const TRUST_INTERVAL_S: RangeInclusive<f64> = 0.001..=24.0 * 3600.0;
}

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
    /// `[router.trust]`: route pinning and who may report distances.
    pub trust: TrustSection,
}

/// `[router.trust]`. Defaults: routes pinned, takeover after 5 s of silence, one warning per
/// 10 s, DISTANCE_SENSOR only from 1/158 (the propsonar sensor).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrustSection {
    /// Pin each (sysid, compid) to the first link it is heard on (false: a system seen on two
    /// links, e.g. radio and cable, is routed to whichever was heard last).
    pub pin_routes: bool,
    /// Seconds a pinned (sysid, compid) must be silent on its link before another link may take it.
    pub takeover_after_s: f64,
    /// Seconds between two impostor warnings (WARN log line and STATUSTEXT to ground stations).
    pub warn_interval_s: f64,
    /// The only (sysid, compid) pairs outside links may send DISTANCE_SENSOR as; [] = anyone.
    pub distance_sensors: Vec<(u8, u8)>,
}

impl Default for TrustSection {
    fn default() -> Self {
        let recommended = TrustOptions::recommended();
        TrustSection {
            pin_routes: recommended.pin_routes,
            takeover_after_s: DEFAULT_TAKEOVER_AFTER.as_secs_f64(),
            warn_interval_s: DEFAULT_WARN_INTERVAL.as_secs_f64(),
            distance_sensors: recommended.distance_sensors,
        }
    }
}

/// A link's `signing = { key_file = "...", mode = "require" }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SigningSection {
    /// 32 raw bytes or 64 hex digits (a trailing newline is fine); read at start.
    pub key_file: PathBuf,
    /// `require`, `sign-outgoing` or `off`.
    pub mode: SigningMode,
    /// Link id in the companion's own signatures on this link (default 0).
    #[serde(default)]
    pub link_id: u8,
}

impl Default for RouterSection {
    fn default() -> Self {
        RouterSection {
            dedup_window_ms: 0,
            forward_unknown: true,
            status_interval_s: DEFAULT_STATUS_INTERVAL_S,
            tlog: None,
            trust: TrustSection::default(),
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
    /// A ground-station link: commands and setpoints only from `command_sysids`, and the
    /// router's warnings go here.
    #[serde(default)]
    pub ground_station: bool,
    /// Sysids a ground-station link may command from (default [255], QGroundControl's).
    pub command_sysids: Option<Vec<u8>>,
    /// MAVLink 2 signing on this link.
    pub signing: Option<SigningSection>,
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

/// A number of seconds within `range`, or a one-line complaint about `what`.
pub fn seconds_within(
    value: f64,
    what: &str,
    range: RangeInclusive<f64>,
) -> Result<Duration, ConfigError> {
    if range.contains(&value) {
        // In range means finite, positive and far below Duration's limit: cannot panic.
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(ConfigError::Invalid(format!(
            "{what} must be a number of seconds from {} to {}, got {value}",
            range.start(),
            range.end()
        )))
    }
}

/// The status-line interval: 0 (no status line) or within [`limits::STATUS_INTERVAL_S`].
pub fn status_interval(value: f64, what: &str) -> Result<Duration, ConfigError> {
    if value == 0.0 {
        return Ok(Duration::ZERO);
    }
    seconds_within(value, what, limits::STATUS_INTERVAL_S).map_err(|_| {
        ConfigError::Invalid(format!(
            "{what} must be 0 (no status line) or a number of seconds from {} to {}, got {value}",
            limits::STATUS_INTERVAL_S.start(),
            limits::STATUS_INTERVAL_S.end()
        ))
    })
}

/// The de-duplication window in milliseconds, within [`limits::DEDUP_WINDOW_MS`].
pub fn dedup_window(ms: u64, what: &str) -> Result<Duration, ConfigError> {
    if limits::DEDUP_WINDOW_MS.contains(&ms) {
        Ok(Duration::from_millis(ms))
    } else {
        Err(ConfigError::Invalid(format!(
            "{what} must be from {} to {} milliseconds, got {ms}",
            limits::DEDUP_WINDOW_MS.start(),
            limits::DEDUP_WINDOW_MS.end()
        )))
    }
}

/// The heartbeat period for `rate_hz` within [`limits::HEARTBEAT_RATE_HZ`].
pub fn heartbeat_period(rate_hz: f64) -> Result<Duration, ConfigError> {
    if limits::HEARTBEAT_RATE_HZ.contains(&rate_hz) {
        Ok(Duration::from_secs_f64(1.0 / rate_hz))
    } else {
        Err(ConfigError::Invalid(format!(
            "heartbeat.rate_hz must be a positive number of Hz from {} to {}, got {rate_hz}",
            limits::HEARTBEAT_RATE_HZ.start(),
            limits::HEARTBEAT_RATE_HZ.end()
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

    /// Checks every number against [`limits`] (also run by [`RunConfig::from_toml`]; call it
    /// again after overriding fields from flags).
    pub fn validate(&self) -> Result<(), ConfigError> {
        status_interval(self.router.status_interval_s, "router.status_interval_s")?;
        dedup_window(self.router.dedup_window_ms, "router.dedup_window_ms")?;
        heartbeat_period(self.heartbeat.rate_hz)?;
        for link in &self.links {
            if let Some(timeout) = link.peer_timeout_s {
                seconds_within(timeout, "link.peer_timeout_s", limits::PEER_TIMEOUT_S)?;
            }
        }
        let trust = &self.router.trust;
        seconds_within(
            trust.takeover_after_s,
            "router.trust.takeover_after_s",
            limits::TRUST_INTERVAL_S,
        )?;
        seconds_within(
            trust.warn_interval_s,
            "router.trust.warn_interval_s",
            limits::TRUST_INTERVAL_S,
        )?;
        Ok(())
    }

    /// Routing rules from `[router]`.
    pub fn router_options(&self) -> RouterOptions {
        let trust = &self.router.trust;
        let or = |s: f64, default| Duration::try_from_secs_f64(s).unwrap_or(default);
        RouterOptions {
            dedup_window: Duration::from_millis(
                self.router.dedup_window_ms.min(*limits::DEDUP_WINDOW_MS.end()),
            ),
            forward_unknown: self.router.forward_unknown,
            trust: TrustOptions {
                pin_routes: trust.pin_routes,
                takeover_after: or(trust.takeover_after_s, DEFAULT_TAKEOVER_AFTER),
                warn_interval: or(trust.warn_interval_s, DEFAULT_WARN_INTERVAL),
                distance_sensors: trust.distance_sensors.clone(),
                statustext_source: (self.heartbeat.system_id, self.heartbeat.component_id),
            },
            signing_clock_at_start: signing_clock_now(),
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
                    Some(s) => seconds_within(s, "link.peer_timeout_s", limits::PEER_TIMEOUT_S)?,
                    None => DEFAULT_PEER_TIMEOUT,
                };
                link.trust = LinkTrust {
                    ground_station: section.ground_station,
                    command_sysids: section
                        .command_sysids
                        .clone()
                        .unwrap_or_else(|| LinkTrust::default().command_sysids),
                };
                link.signing = match &section.signing {
                    Some(signing) => link_signing(&link.name, signing)?,
                    None => None,
                };
                Ok(link)
            })
            .collect()
    }
}

/// The wall clock as a signing timestamp (10 us units since 2015-01-01 UTC); 0 if the clock is
/// before 1970.
pub fn signing_clock_now() -> u64 {
    timestamp_from_unix(
        SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default(),
    )
}

/// Reads a link's signing key (not for `mode = "off"`).
fn link_signing(name: &str, section: &SigningSection) -> Result<Option<LinkSigning>, ConfigError> {
    if section.mode == SigningMode::Off {
        return Ok(None);
    }
    let path = section.key_file.display();
    let bytes = std::fs::read(&section.key_file).map_err(|e| {
        ConfigError::Invalid(format!("link `{name}`: cannot read signing key {path}: {e}"))
    })?;
    let key = SigningKey::from_file_bytes(&bytes)
        .map_err(|e| ConfigError::Invalid(format!("link `{name}`: signing key {path}: {e}")))?;
    Ok(Some(LinkSigning { key, mode: section.mode, link_id: section.link_id }))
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

    /// A file in the temp dir unique to this process and test.
    fn temp_file(name: &str, content: &[u8]) -> PathBuf {
        let path = std::env::temp_dir().join(format!("propsonar-{}-{name}", std::process::id()));
        std::fs::write(&path, content).expect("temp dir is writable");
        path
    }

    #[test]
    fn trust_defaults_are_on_and_follow_the_heartbeat_id() {
        let config = RunConfig::from_toml("[heartbeat]\nsystem_id = 2\n", "c.toml").expect("valid");
        let trust = config.router_options().trust;
        assert!(trust.pin_routes);
        assert_eq!(trust.takeover_after, DEFAULT_TAKEOVER_AFTER);
        assert_eq!(trust.distance_sensors, vec![(1, 158)]);
        assert_eq!(trust.statustext_source, (2, 191));
        let text = "[router.trust]\npin_routes = false\ntakeover_after_s = 2.5\ndistance_sensors = [[1, 158], [1, 1]]\n";
        let trust = RunConfig::from_toml(text, "c.toml").expect("valid").router_options().trust;
        assert!(!trust.pin_routes);
        assert_eq!(trust.takeover_after, Duration::from_millis(2500));
        assert_eq!(trust.distance_sensors, vec![(1, 158), (1, 1)]);
    }

    #[test]
    fn links_take_ground_station_rules_and_a_signing_key() {
        let hex = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f\n";
        let key = temp_file("good.key", hex.as_bytes());
        let text = format!(
            "[[link]]\nspec = \"udp-server:127.0.0.1:14550\"\nground_station = true\n\
             command_sysids = [255, 254]\nsigning = {{ key_file = {:?}, mode = \"require\", link_id = 4 }}\n\
             [[link]]\nspec = \"udp-server:127.0.0.1:14551\"\n",
            key.display().to_string()
        );
        let links = RunConfig::from_toml(&text, "c.toml").and_then(|c| c.link_configs());
        let links = links.expect("valid links");
        assert_eq!(
            links[0].trust,
            LinkTrust { ground_station: true, command_sysids: vec![255, 254] }
        );
        let signing = links[0].signing.as_ref().expect("signing on");
        assert_eq!((signing.mode, signing.link_id), (SigningMode::Require, 4));
        let expected: [u8; 32] = std::array::from_fn(|i| i as u8);
        assert_eq!(signing.key.as_bytes(), &expected);
        assert_eq!(links[1].trust, LinkTrust::default());
        assert!(links[1].signing.is_none());
        let _ = std::fs::remove_file(key);
    }

    #[test]
    fn signing_errors_are_one_line_and_name_the_link() {
        let short = temp_file("short.key", b"abcd\n");
        let missing = std::env::temp_dir().join("propsonar-no-such.key");
        let link = |signing: &str| {
            format!("[[link]]\nspec = \"tcp-server:127.0.0.1:5760\"\nname = \"gcs\"\nsigning = {signing}\n")
        };
        let cases = [
            (
                link(&format!(
                    "{{ key_file = {:?}, mode = \"require\" }}",
                    short.display().to_string()
                )),
                "link `gcs`: signing key",
            ),
            (
                link(&format!(
                    "{{ key_file = {:?}, mode = \"require\" }}",
                    missing.display().to_string()
                )),
                "cannot read signing key",
            ),
            (link("{ key_file = \"k\", mode = \"sometimes\" }"), "unknown variant `sometimes`"),
            (link("{ mode = \"require\" }"), "missing field `key_file`"),
            (
                "[router.trust]\ntakeover_after_s = -1\n".to_string(),
                "router.trust.takeover_after_s",
            ),
            ("[router.trust]\nwarn_interval_s = nan\n".to_string(), "router.trust.warn_interval_s"),
        ];
        for (text, expected) in cases {
            let err =
                RunConfig::from_toml(&text, "c.toml").and_then(|c| c.link_configs().map(|_| c));
            let message = err.expect_err(&text).to_string();
            assert!(message.contains(expected), "{message:?} should contain {expected:?}");
            assert!(!message.contains('\n'), "{message:?} is not one line");
        }
        // mode = "off" needs no readable key.
        let off =
            link(&format!("{{ key_file = {:?}, mode = \"off\" }}", missing.display().to_string()));
        let links = RunConfig::from_toml(&off, "c.toml").and_then(|c| c.link_configs());
        assert!(links.expect("off is valid")[0].signing.is_none());
        let _ = std::fs::remove_file(short);
    }

    #[test]
    fn the_trusted_example_config_parses_with_the_default_trust_rules() {
        let text = include_str!("../../examples/run/trusted.toml");
        let config = RunConfig::from_toml(text, "trusted.toml").expect("example is valid");
        assert_eq!(config.router.trust, TrustSection::default());
        let gcs = &config.links[1];
        assert!(gcs.ground_station);
        assert_eq!(gcs.command_sysids, Some(vec![255]));
        let signing = gcs.signing.as_ref().expect("signing");
        assert_eq!((signing.mode, signing.link_id), (SigningMode::Require, 1));
    }

    /// The values issue 12 found panicking or flooding, and the edges of every range.
    const EXTREMES: [f64; 9] = [0.0, -1.0, -0.0, f64::NAN, f64::INFINITY, 1e20, 1e-20, 1e9, -1e20];

    /// Every numeric field of the run config, as a TOML document with `value` in it.
    fn documents(value: &str) -> Vec<(String, &'static str)> {
        vec![
            (format!("[router]\nstatus_interval_s = {value}\n"), "router.status_interval_s"),
            (format!("[heartbeat]\nrate_hz = {value}\n"), "heartbeat.rate_hz"),
            (
                format!("[router.trust]\ntakeover_after_s = {value}\n"),
                "router.trust.takeover_after_s",
            ),
            (
                format!("[router.trust]\nwarn_interval_s = {value}\n"),
                "router.trust.warn_interval_s",
            ),
            (
                format!(
                    "[[link]]\nspec = \"udp-server:127.0.0.1:14550\"\npeer_timeout_s = {value}\n"
                ),
                "link.peer_timeout_s",
            ),
        ]
    }

    fn toml_number(value: f64) -> String {
        // toml's own writer spells the non-finite floats nan / inf / -inf, as TOML does.
        toml::Value::Float(value).to_string()
    }

    /// Loads `text` and builds everything a run builds from it; must not panic.
    fn load(text: &str) -> Result<(), ConfigError> {
        let config = RunConfig::from_toml(text, "x.toml")?;
        config.link_configs()?;
        let _ = config.router_options();
        let _ = config.heartbeat.period();
        Ok(())
    }

    #[test]
    fn extreme_values_are_one_line_errors_naming_the_field() {
        for value in EXTREMES {
            for (text, field) in documents(&toml_number(value)) {
                let zero_means_off = field == "router.status_interval_s" && value == 0.0;
                match load(&text) {
                    Ok(()) => assert!(zero_means_off, "{field} = {value} was accepted"),
                    Err(e) => {
                        let message = e.to_string();
                        assert!(message.contains(field), "{message:?} should name {field}");
                        assert!(!message.contains('\n'), "{message:?} is not one line");
                    }
                }
            }
        }
        let flood = RunConfig::from_toml("[heartbeat]\nrate_hz = 1e9\n", "x.toml");
        assert!(flood.is_err(), "a 1e9 Hz heartbeat is a flood");
        let dedup =
            RunConfig::from_toml("[router]\ndedup_window_ms = 9223372036854775807\n", "x.toml");
        assert!(dedup.expect_err("i64::MAX ms").to_string().contains("router.dedup_window_ms"));
    }

    #[test]
    fn values_inside_the_ranges_load() {
        for (rate_hz, timeout_s, status_s) in [(0.1, 0.1, 0.1), (50.0, 86_400.0, 86_400.0)] {
            let text = format!(
                "[router]\nstatus_interval_s = {status_s:?}\n[heartbeat]\nrate_hz = {rate_hz:?}\n\
                 [[link]]\nspec = \"udp-server:127.0.0.1:14550\"\npeer_timeout_s = {timeout_s:?}\n"
            );
            load(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        }
    }

    proptest::proptest! {
        #[test]
        fn any_number_in_any_field_loads_or_fails_cleanly(value in proptest::num::f64::ANY) {
            for (text, field) in documents(&toml_number(value)) {
                if let Err(e) = load(&text) {
                    let message = e.to_string();
                    proptest::prop_assert!(message.contains(field) && !message.contains('\n'), "{}", message);
                }
            }
        }

        #[test]
        fn any_dedup_window_loads_or_fails_cleanly(ms in proptest::num::u64::ANY) {
            let text = format!("[router]\ndedup_window_ms = {ms}\n");
            // TOML integers are i64: beyond that the parser itself says so, on one line.
            if let Err(e) = load(&text) {
                proptest::prop_assert!(!e.to_string().contains('\n'));
            }
        }
    }
}
