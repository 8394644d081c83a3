//! The hub between whatever makes updates (the estimator, the MAVLink tap, the link poller) and
//! the browsers: `publish` never waits. Each update is serialised once and broadcast on a bounded
//! queue; a browser that falls behind loses its own oldest updates (counted), never stalls the
//! publisher. The latest update of each kind, and the last [`HISTORY_LEN`] estimates and heatmap
//! rows, are kept so a page that connects late is current at once with its heatmap filled.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use serde::Serialize;
use tokio::sync::broadcast;

/// Updates queued per browser before its oldest are dropped (about 10 s of estimates at 20 Hz
/// plus their series).
pub const CLIENT_QUEUE_LEN: usize = 512;
/// Estimates and heatmap rows a new page gets (the page's 600 columns, with their estimates).
pub const HISTORY_LEN: usize = 1200;

/// One link's counters as the page shows them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LinkRow {
    pub name: String,
    pub rx_frames: u64,
    pub tx_frames: u64,
    pub rx_dropped: u64,
    pub tx_dropped: u64,
}

/// What the page shows; one JSON object per websocket message, tagged by `type`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Update {
    /// What is being shown (the page's title).
    Source { name: String },
    /// The latest estimate.
    Estimate { time_s: f64, distance_m: f64, delay_s: f64, quality: u8, detected: bool },
    /// One delay series for the heatmap: `levels[j]` (0..=255, scaled to the row's max) covers
    /// delay `first_delay_s + j * delay_step_s`.
    Series { time_s: f64, first_delay_s: f64, delay_step_s: f64, levels: Vec<u8> },
    /// Every link's counters.
    Links { links: Vec<LinkRow> },
    /// The controller (or autopilot) state and the commanded wall distance, if any.
    Controller { state: String, target_m: Option<f64> },
    /// Named counters of the input (frames, dropouts, ...).
    Counters { counters: Vec<(String, u64)> },
}

impl Update {
    /// Estimates and rows make the heatmap's history; the other kinds only matter as their latest.
    fn is_history(&self) -> bool {
        matches!(self, Update::Estimate { .. } | Update::Series { .. })
    }

    fn kind(&self) -> &'static str {
        match self {
            Update::Source { .. } => "source",
            Update::Estimate { .. } => "estimate",
            Update::Series { .. } => "series",
            Update::Links { .. } => "links",
            Update::Controller { .. } => "controller",
            Update::Counters { .. } => "counters",
        }
    }
}

/// Levels of a heatmap row: `values` (magnitudes) scaled so the row's largest is 255.
pub fn row_levels(values: &[f32]) -> Vec<u8> {
    let max = values.iter().copied().filter(|v| v.is_finite()).map(f32::abs).fold(0.0, f32::max);
    if max <= 0.0 {
        return vec![0; values.len()];
    }
    values
        .iter()
        .map(|v| if v.is_finite() { (v.abs() / max * 255.0).round() as u8 } else { 0 })
        .collect()
}

/// The publishers' side (cheap to clone).
#[derive(Debug, Clone)]
pub struct Hub {
    tx: broadcast::Sender<Arc<str>>,
    kept: Arc<Mutex<Kept>>,
    lagged: Arc<AtomicU64>,
}

/// What a page that connects now is sent first.
#[derive(Debug, Default)]
struct Kept {
    latest: BTreeMap<&'static str, Arc<str>>,
    history: VecDeque<Arc<str>>,
}

impl Default for Hub {
    fn default() -> Self {
        Self::new()
    }
}

impl Hub {
    pub fn new() -> Self {
        let (tx, _) = broadcast::channel(CLIENT_QUEUE_LEN);
        Self { tx, kept: Arc::default(), lagged: Arc::default() }
    }

    /// Sends `update` to every connected page without waiting.
    pub fn publish(&self, update: &Update) {
        let Ok(json) = serde_json::to_string(update) else { return };
        let json: Arc<str> = json.into();
        if let Ok(mut kept) = self.kept.lock() {
            if update.is_history() {
                if kept.history.len() == HISTORY_LEN {
                    kept.history.pop_front();
                }
                kept.history.push_back(Arc::clone(&json));
            } else {
                kept.latest.insert(update.kind(), Arc::clone(&json));
            }
        }
        // No page connected is not an error.
        let _ = self.tx.send(json);
    }

    /// What a page gets when it connects: the latest update of every kind, then the recent
    /// estimates and rows in the order they were made.
    pub fn snapshot(&self) -> Vec<Arc<str>> {
        self.kept
            .lock()
            .map(|k| k.latest.values().chain(k.history.iter()).cloned().collect())
            .unwrap_or_default()
    }

    /// A new page's queue.
    pub(crate) fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.tx.subscribe()
    }

    /// Counts updates a slow page lost.
    pub(crate) fn count_lagged(&self, n: u64) {
        self.lagged.fetch_add(n, Ordering::Relaxed);
    }

    /// Updates lost by slow pages so far (all pages together).
    pub fn lagged(&self) -> u64 {
        self.lagged.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn publishing_without_pages_or_to_a_stalled_page_never_blocks() {
        let hub = Hub::new();
        let estimate = |d: f64| Update::Estimate {
            time_s: d,
            distance_m: d,
            delay_s: 0.0,
            quality: 50,
            detected: true,
        };
        hub.publish(&estimate(0.1));
        let mut stalled = hub.subscribe();
        for k in 0..(CLIENT_QUEUE_LEN * 3) {
            hub.publish(&estimate(k as f64));
        }
        // the stalled page lost its oldest updates, and only it
        match stalled.try_recv() {
            Err(broadcast::error::TryRecvError::Lagged(n)) => {
                assert_eq!(n as usize, CLIENT_QUEUE_LEN * 2)
            }
            other => panic!("expected a lag, got {other:?}"),
        }
        // a new page gets the recent history, bounded, newest last
        let snapshot = hub.snapshot();
        assert_eq!(snapshot.len(), HISTORY_LEN);
        let newest = snapshot.last().expect("newest");
        assert!(newest.contains(&format!("\"distance_m\":{}", CLIENT_QUEUE_LEN * 3 - 1)));
    }

    #[test]
    fn row_levels_scale_to_the_row_maximum() {
        assert_eq!(row_levels(&[0.0, -0.5, 1.0, f32::NAN]), vec![0, 128, 255, 0]);
        assert_eq!(row_levels(&[0.0, 0.0]), vec![0, 0]);
    }
}
