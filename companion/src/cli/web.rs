//! `--web ADDR` of `listen`, `sitl` and `run`: binds the live web view (an address that cannot be
//! bound is bad input), serves it, publishes the router's link counters, and taps the router's
//! MAVLink for what the command does not publish itself. `TappedSensor` publishes a simulated
//! acoustic sensor's estimates and delay series straight from its estimator (`sitl --web`).

use std::net::SocketAddr;
use std::time::Duration;

use propsonar_dsp::{EstimatorConfig, Geometry};
use propsonar_router::RouterHandle;
use propsonar_sitl::sensor::{SensorFrame, SensorReading, SensorWrapper, WallSensor};
use propsonar_web::tap::MavlinkView;
use propsonar_web::{Hub, Update};

use super::CliError;

/// How often the page's link counters are refreshed.
const LINKS_PERIOD: Duration = Duration::from_secs(1);

/// A running web view.
#[derive(Debug)]
pub(crate) struct WebView {
    pub hub: Hub,
    server: tokio::task::JoinHandle<()>,
}

/// Starts the web view of `hub` at `addr` on the current runtime: `source` titles the page, `tap`
/// (if any) says what to take from the router's MAVLink.
pub(crate) async fn start(
    addr: SocketAddr,
    router: &RouterHandle,
    hub: Hub,
    source: Update,
    tap: Option<MavlinkView>,
) -> Result<WebView, CliError> {
    let listener = propsonar_web::bind(addr)
        .await
        .map_err(|e| CliError::input(format!("--web {addr}: {e}")))?;
    hub.publish(&source);
    let server = propsonar_web::serve(listener, hub.clone());
    tokio::spawn(propsonar_web::tap::poll_links(hub.clone(), router.clone(), LINKS_PERIOD));
    if let Some(view) = tap {
        let link =
            router.add_internal_link("web").await.map_err(|e| CliError::Runtime(e.into()))?;
        tokio::spawn(propsonar_web::tap::tap(hub.clone(), link, view));
    }
    tracing::info!("web view at {}", propsonar_web::page_url(addr));
    Ok(WebView { hub, server })
}

impl WebView {
    /// Stops serving; logs what slow pages lost.
    pub(crate) fn stop(self) {
        if self.hub.lagged() > 0 {
            tracing::info!("web view: {} updates dropped for slow pages", self.hub.lagged());
        }
        self.server.abort();
    }
}

/// The lags of the estimator's distance range, for heatmap rows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowLags {
    first: usize,
    end: usize,
    sample_rate_hz: f64,
}

impl RowLags {
    pub(crate) fn new(config: &EstimatorConfig, geometry: &Geometry) -> Self {
        let fs = f64::from(config.sample_rate_hz);
        let lag = |d: f32| f64::from(geometry.echo_delay_s(d)) * fs;
        Self {
            first: lag(config.min_distance_m).floor().max(0.0) as usize,
            end: (lag(config.max_distance_m).ceil() as usize + 2).min(config.frame_len),
            sample_rate_hz: fs,
        }
    }

    /// The heatmap row of `series` made at `time_s`.
    pub(crate) fn row(&self, time_s: f64, series: &[f32]) -> Update {
        let rows = &series[self.first.min(series.len())..self.end.min(series.len())];
        Update::Series {
            time_s,
            first_delay_s: self.first as f64 / self.sample_rate_hz,
            delay_step_s: 1.0 / self.sample_rate_hz,
            levels: propsonar_web::row_levels(rows),
        }
    }
}

/// A simulated sensor whose readings and delay series also go to the web view.
#[derive(Debug)]
pub(crate) struct TappedSensor {
    inner: Box<dyn WallSensor>,
    hub: Hub,
    lags: RowLags,
    geometry: Geometry,
}

impl TappedSensor {
    /// `inner` runs the dsp's default config on the paper's vehicle (the SITL acoustic sensor).
    pub(crate) fn new(inner: Box<dyn WallSensor>, hub: Hub) -> Self {
        let geometry = Geometry::paper_vehicle();
        let config = EstimatorConfig::default();
        Self { inner, hub, lags: RowLags::new(&config, &geometry), geometry }
    }
}

impl SensorWrapper for TappedSensor {
    fn inner(&self) -> &dyn WallSensor {
        self.inner.as_ref()
    }

    fn measure_wrapped(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading> {
        let reading = self.inner.measure(frame)?;
        let time_s = frame.t1.as_secs_f64();
        self.hub.publish(&Update::Estimate {
            time_s,
            distance_m: reading.distance_m,
            delay_s: f64::from(self.geometry.echo_delay_s(reading.distance_m as f32)),
            quality: reading.quality,
            detected: reading.detected,
        });
        if let Some(series) = self.inner.delay_series() {
            self.hub.publish(&self.lags.row(time_s, &series));
        }
        Some(reading)
    }
}
