//! Trust rules of the routing core (sans-IO): each (sysid, compid) is pinned to the link it was
//! first heard on, so an impostor elsewhere cannot take its route, and per-link rules say who may
//! command the vehicle or report distances. Not signing (see `signing`), not filters (`filter`).

use std::collections::BTreeMap;

use propsonar_time::{Duration, Instant};

use propsonar_dialect::propsonar::{MavSeverity, STATUSTEXT_DATA};
// Deprecated messages (MISSION_ITEM, SET_MODE, ...) are still sent by older ground stations.
#[allow(deprecated)]
use propsonar_dialect::propsonar::{
    COMMAND_INT_DATA, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA, MISSION_ACK_DATA,
    MISSION_CLEAR_ALL_DATA, MISSION_COUNT_DATA, MISSION_CURRENT_DATA, MISSION_ITEM_DATA,
    MISSION_ITEM_INT_DATA, MISSION_ITEM_REACHED_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_INT_DATA, MISSION_REQUEST_LIST_DATA, MISSION_REQUEST_PARTIAL_LIST_DATA,
    MISSION_SET_CURRENT_DATA, MISSION_WRITE_PARTIAL_LIST_DATA, PARAM_SET_DATA, SET_MODE_DATA,
    SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use propsonar_dialect::{encode, MavHeader, MavMessage, MavlinkVersion, Message, MessageData};

use crate::mavframe::FrameHeader;
use crate::LinkId;

/// QGroundControl's (and MAVProxy's) default system id.
pub const GROUND_STATION_SYSID: u8 = 255;
/// The propsonar sensor's default sender: the vehicle's sysid 1, MAV_COMP_ID_PERIPHERAL (158).
pub const DEFAULT_SENSOR: (u8, u8) = (1, 158);
/// A pinned route moves to another link only after its link has been silent this long for that
/// (sysid, compid): five missed 1 Hz heartbeats, when a ground station already shows it lost.
pub const DEFAULT_TAKEOVER_AFTER: Duration = Duration::from_secs(5);
/// At most one warning (log line and STATUSTEXT) of each kind (impostor, refused command or sensor
/// report) per this interval.
pub const DEFAULT_WARN_INTERVAL: Duration = Duration::from_secs(10);

/// Messages that command the vehicle or change what it does: from a ground-station link only the
/// link's configured sysids may send them.
#[allow(deprecated)]
pub const COMMAND_MSG_IDS: [u32; 19] = [
    COMMAND_LONG_DATA::ID,
    COMMAND_INT_DATA::ID,
    SET_POSITION_TARGET_LOCAL_NED_DATA::ID,
    SET_POSITION_TARGET_GLOBAL_INT_DATA::ID,
    SET_MODE_DATA::ID,
    PARAM_SET_DATA::ID,
    MISSION_ACK_DATA::ID,
    MISSION_CLEAR_ALL_DATA::ID,
    MISSION_COUNT_DATA::ID,
    MISSION_CURRENT_DATA::ID,
    MISSION_ITEM_DATA::ID,
    MISSION_ITEM_INT_DATA::ID,
    MISSION_ITEM_REACHED_DATA::ID,
    MISSION_REQUEST_DATA::ID,
    MISSION_REQUEST_INT_DATA::ID,
    MISSION_REQUEST_LIST_DATA::ID,
    MISSION_REQUEST_PARTIAL_LIST_DATA::ID,
    MISSION_SET_CURRENT_DATA::ID,
    MISSION_WRITE_PARTIAL_LIST_DATA::ID,
];
/// DISTANCE_SENSOR's message id.
pub const DISTANCE_SENSOR_MSG_ID: u32 = DISTANCE_SENSOR_DATA::ID;

/// Router-wide trust rules. [`TrustOptions::default`] is off (plain mavlink-router behaviour, as
/// [`crate::RouterOptions::default`]); [`TrustOptions::recommended`] is what the run config uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrustOptions {
    /// Pin each (sysid, compid) to the first link it is heard on. Off, a system heard on two
    /// links (a radio next to a cable) is routed to whichever was heard last.
    pub pin_routes: bool,
    /// A pinned (sysid, compid) moves to another link once silent this long on its own.
    pub takeover_after: Duration,
    /// Minimum time between two warnings of a kind (the counters count every frame).
    pub warn_interval: Duration,
    /// The only senders outside links may send DISTANCE_SENSOR as; empty = anyone.
    pub distance_sensors: Vec<(u8, u8)>,
    /// Sender of the router's STATUSTEXT warnings (the companion's heartbeat id).
    pub statustext_source: (u8, u8),
}

impl Default for TrustOptions {
    fn default() -> Self {
        TrustOptions {
            pin_routes: false,
            takeover_after: DEFAULT_TAKEOVER_AFTER,
            warn_interval: DEFAULT_WARN_INTERVAL,
            distance_sensors: Vec::new(),
            statustext_source: (1, 191),
        }
    }
}

impl TrustOptions {
    /// Routes pinned, the default sensor the only DISTANCE_SENSOR source.
    pub fn recommended() -> Self {
        TrustOptions {
            pin_routes: true,
            distance_sensors: vec![DEFAULT_SENSOR],
            ..TrustOptions::default()
        }
    }
}

/// How a link is trusted. The default is an ordinary link: no command rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkTrust {
    /// A ground-station link: commands and setpoints ([`COMMAND_MSG_IDS`]) only from
    /// `command_sysids`; the router's warnings go to such links.
    pub ground_station: bool,
    /// Sysids a ground-station link may command from.
    pub command_sysids: Vec<u8>,
}

impl Default for LinkTrust {
    fn default() -> Self {
        LinkTrust { ground_station: false, command_sysids: vec![GROUND_STATION_SYSID] }
    }
}

/// Why a frame was refused by the trust rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Its (sysid, compid) is pinned to another link that is still talking.
    Impostor {
        /// The link the sender is pinned to.
        pinned: LinkId,
    },
    /// A command or setpoint from a sysid the ground-station link is not configured for.
    CommandNotAllowed,
    /// DISTANCE_SENSOR from a sender other than the configured sensors.
    SensorNotAllowed,
}

/// A warning to log and send to the ground stations as STATUSTEXT (already rate-limited).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Alert {
    /// The sender the frame claimed to be.
    pub source: (u8, u8),
    /// The link the refused frame came in on.
    pub link: LinkId,
    /// Why it was refused.
    pub refusal: Refusal,
    /// Message id of the refused frame.
    pub msg_id: u32,
    /// Refusals of the same kind not warned about since the previous alert.
    pub suppressed: u64,
}

impl Alert {
    /// The STATUSTEXT line (cut to the message's 50 bytes when sent).
    pub fn text(&self, link_name: &str) -> String {
        let (sysid, compid) = self.source;
        let more =
            if self.suppressed > 0 { format!(" (+{})", self.suppressed) } else { String::new() };
        match self.refusal {
            Refusal::Impostor { .. } => format!("impostor {sysid}/{compid} on {link_name}{more}"),
            Refusal::CommandNotAllowed | Refusal::SensorNotAllowed => {
                format!(
                    "refused {} from {sysid}/{compid} on {link_name}{more}",
                    message_name(self.msg_id)
                )
            }
        }
    }
}

/// The dialect's name of a message id (its number if unknown).
fn message_name(msg_id: u32) -> String {
    MavMessage::default_message_from_id(msg_id)
        .map_or_else(|| format!("msg {msg_id}"), |m| m.message_name().to_string())
}

/// At most one warning per interval; the others are counted.
#[derive(Debug, Default)]
struct WarningLimit {
    last: Option<Instant>,
    suppressed: u64,
}

impl WarningLimit {
    /// `Some(suppressed since the last warning)` when a warning may go out at `now`.
    fn admit(&mut self, now: Instant, interval: Duration) -> Option<u64> {
        if self.last.is_some_and(|at| now.saturating_duration_since(at) < interval) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.suppressed))
    }
}

#[derive(Debug, Clone, Copy)]
struct Pin {
    link: LinkId,
    last_heard: Instant,
}

/// The pins and the warning rate limits (one per kind: a flood of refused commands cannot hide
/// an impostor, nor become a STATUSTEXT flood).
#[derive(Debug, Default)]
#[repr(C)]
pub(crate) struct Trust {
    /// `options.pin_routes` and `options.takeover_after`, beside the pins (what every frame reads).
    pin_routes: bool,
    takeover_after: Duration,
    pins: BTreeMap<(u8, u8), Pin>,
    options: TrustOptions,
    impostor_warnings: WarningLimit,
    refusal_warnings: WarningLimit,
}

impl Trust {
    pub(crate) fn new(options: TrustOptions) -> Self {
        Trust {
            pin_routes: options.pin_routes,
            takeover_after: options.takeover_after,
            options,
            ..Trust::default()
        }
    }

    pub(crate) fn options(&self) -> &TrustOptions {
        &self.options
    }

    /// The per-link rules for a frame from an outside link (message type against sender).
    pub(crate) fn permits(&self, link: &LinkTrust, header: &FrameHeader) -> Result<(), Refusal> {
        // The message id first: the link's rules are read only for commands (at 1k frames/s
        // each line read is a cache miss).
        if COMMAND_MSG_IDS.contains(&header.msg_id)
            && link.ground_station
            && !link.command_sysids.contains(&header.sysid)
        {
            return Err(Refusal::CommandNotAllowed);
        }
        let sensors = &self.options.distance_sensors;
        if header.msg_id == DISTANCE_SENSOR_MSG_ID
            && !sensors.is_empty()
            && !sensors.contains(&(header.sysid, header.compid))
        {
            return Err(Refusal::SensorNotAllowed);
        }
        Ok(())
    }

    /// Whether `link` may speak as `source` now; `pin` (checksum-verified frames only) records the
    /// claim: a new source is pinned to `link`, its own link refreshes the pin, and a pin silent
    /// for `takeover_after` moves. Returns the previous link when a pin moved.
    pub(crate) fn claim(
        &mut self,
        now: Instant,
        link: LinkId,
        source: (u8, u8),
        pin: bool,
    ) -> Result<Option<LinkId>, Refusal> {
        if !self.pin_routes {
            return Ok(None);
        }
        let takeover_after = self.takeover_after;
        match self.pins.get_mut(&source) {
            Some(p) if p.link == link => {
                if pin {
                    p.last_heard = p.last_heard.max(now);
                }
                Ok(None)
            }
            Some(p) if now.saturating_duration_since(p.last_heard) < takeover_after => {
                Err(Refusal::Impostor { pinned: p.link })
            }
            Some(p) => {
                let previous = p.link;
                if pin {
                    *p = Pin { link, last_heard: now };
                    Ok(Some(previous))
                } else {
                    Ok(None)
                }
            }
            None => {
                if pin {
                    self.pins.insert(source, Pin { link, last_heard: now });
                }
                Ok(None)
            }
        }
    }

    /// Counts a refused frame; returns an alert when its kind's rate limit lets one through.
    pub(crate) fn alert(
        &mut self,
        now: Instant,
        link: LinkId,
        header: &FrameHeader,
        refusal: Refusal,
    ) -> Option<Alert> {
        let limit = match refusal {
            Refusal::Impostor { .. } => &mut self.impostor_warnings,
            Refusal::CommandNotAllowed | Refusal::SensorNotAllowed => &mut self.refusal_warnings,
        };
        let suppressed = limit.admit(now, self.options.warn_interval)?;
        let source = (header.sysid, header.compid);
        Some(Alert { source, link, refusal, msg_id: header.msg_id, suppressed })
    }

    /// The link a source is pinned to, if any.
    pub(crate) fn pinned_link(&self, source: (u8, u8)) -> Option<LinkId> {
        self.pins.get(&source).map(|p| p.link)
    }

    /// Forgets every pin on a removed link.
    pub(crate) fn forget_link(&mut self, link: LinkId) {
        self.pins.retain(|_, p| p.link != link);
    }
}

/// One MAVLink 2 STATUSTEXT frame (severity WARNING) from `source`; the text is cut to the
/// message's 50 bytes. `None` only if the dialect cannot encode it.
pub(crate) fn statustext_frame(source: (u8, u8), sequence: u8, text: &str) -> Option<Vec<u8>> {
    let message = MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_WARNING,
        text: text.into(),
        id: 0,
        chunk_seq: 0,
    });
    let header = MavHeader { system_id: u32::from(source.0), component_id: source.1, sequence };
    let mut buf = [0u8; propsonar_dialect::MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, &message, &mut buf).ok()?;
    Some(buf[..len].to_vec())
}
