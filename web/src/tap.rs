//! Feeds the hub from MAVLink: a tap on the router (an internal link that sees every broadcast
//! frame) turns the acoustic sensor's DISTANCE_SENSOR and PROPSONAR_DELAY_SERIES into estimates
//! and heatmap rows, and the autopilot's HEARTBEAT into its state; a poller publishes every
//! link's counters. So `run`, `sitl` and `listen` show the same page from the same messages.

use std::time::Duration;

use propsonar_dialect::delay_series::DelaySeriesAssembler;
use propsonar_dialect::propsonar::{MavAutopilot, MavDistanceSensor, MavModeFlag};
use propsonar_dialect::{Decoder, MavMessage};
use propsonar_router::{InternalLink, RouterHandle};

use crate::hub::{row_levels, Hub, LinkRow, Update};

/// Longest delay series the tap rebuilds (elements; the firmware sends a few hundred).
const MAX_SERIES_ELEMENTS: usize = 4096;

/// What the tap keeps between frames.
#[derive(Debug, Default)]
pub struct MavlinkView {
    assembler: Box<DelaySeriesAssembler<MAX_SERIES_ELEMENTS>>,
    /// Leave estimates and rows to another publisher (one that sees the estimator itself).
    controller_only: bool,
}

impl MavlinkView {
    /// A view of everything: estimates, rows and the autopilot's state.
    pub fn all() -> Self {
        Self::default()
    }

    /// A view of the autopilot's state only.
    pub fn controller_only() -> Self {
        Self { controller_only: true, ..Self::default() }
    }

    /// The update one decoded message makes, if any.
    pub fn on_message(&mut self, message: &MavMessage) -> Option<Update> {
        match message {
            MavMessage::DISTANCE_SENSOR(d)
                if !self.controller_only
                    && d.mavtype == MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND =>
            {
                Some(Update::Estimate {
                    time_s: f64::from(d.time_boot_ms) / 1000.0,
                    distance_m: f64::from(d.current_distance) / 100.0,
                    delay_s: f64::NAN,
                    quality: d.signal_quality,
                    detected: d.current_distance <= d.max_distance,
                })
            }
            MavMessage::PROPSONAR_DELAY_SERIES(s) if !self.controller_only => {
                let complete = self.assembler.push(s).ok()?;
                let fs = f64::from(s.sample_rate_hz.max(1));
                complete.then(|| Update::Series {
                    time_s: f64::from(s.time_boot_ms) / 1000.0,
                    first_delay_s: f64::from(s.first_lag) / fs,
                    delay_step_s: f64::from(s.lag_step.max(1)) / fs,
                    levels: row_levels(self.assembler.values()),
                })
            }
            MavMessage::HEARTBEAT(h) if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID => {
                let armed = h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                Some(Update::Controller {
                    state: format!(
                        "{}, mode {}, {:?}",
                        if armed { "armed" } else { "disarmed" },
                        h.custom_mode,
                        h.system_status
                    ),
                    target_m: None,
                })
            }
            _ => None,
        }
    }
}

/// Publishes what `view` makes of the frames arriving on `link` until the router closes it.
pub async fn tap(hub: Hub, mut link: InternalLink, mut view: MavlinkView) {
    let mut decoder: Decoder<MavMessage> = Decoder::new();
    while let Some(frame) = link.rx.recv().await {
        for decoded in decoder.feed(&frame).flatten() {
            if let Some(update) = view.on_message(&decoded.message) {
                hub.publish(&update);
            }
        }
    }
}

/// Publishes every link's counters each `every` until the router is gone.
pub async fn poll_links(hub: Hub, router: RouterHandle, every: Duration) {
    let mut tick = tokio::time::interval(every);
    loop {
        tick.tick().await;
        let Ok(reports) = router.counters().await else { return };
        let links = reports
            .into_iter()
            .map(|r| LinkRow {
                name: r.name,
                rx_frames: r.counters.rx_frames,
                tx_frames: r.counters.tx_frames,
                rx_dropped: r.counters.rx_dropped + r.counters.rx_overflow,
                tx_dropped: r.counters.tx_dropped,
            })
            .collect();
        hub.publish(&Update::Links { links });
    }
}
