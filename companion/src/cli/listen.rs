//! `propsonar listen`: real-time estimation from live audio, a sound card (cpal, `--device`) or a
//! pipe on standard input (`-`: WAV found by its RIFF header, or raw PCM), through the pipeline
//! `estimate` uses (`cli::pipeline`: Framer -> Estimator, frame by frame as hops complete). Writes
//! the records to stdout and/or sends DISTANCE_SENSOR, PROPSONAR_STATUS, PROPSONAR_DELAY_SERIES
//! and HEARTBEAT onto MAVLink links, and can serve the live web view. A `--geometry` with 3..=8 mics
//! runs the array path instead (`array_run`: the angle columns, the oriented DISTANCE_SENSOR,
//! OBSTACLE_DISTANCE and the angle in PROPSONAR_RANGE). Dropouts (stalls, overruns,
//! stream errors) are counted and logged; the end of the input ends the run with a summary line.

mod array_run;
pub mod array_telemetry;
mod telemetry;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use propsonar_audio::live::{Chunk, DropoutKind, LiveSource, PipeKind, PipeSource, RawSpec};
use propsonar_audio::{RawFormat, STDIN_NAME};
use propsonar_dialect::DistanceSensorConfig;
use propsonar_web::{Hub, Update};

use super::array::array_geometry;
use super::pipeline::{load_dsp_geometry, EstimatorArgs, Pipeline, RecordWriter};
use super::web::RowLags;
use super::{parse_links, CliError};
use telemetry::{InputHealth, SensorTelemetry};

/// Frames read per block from a pipe: small, so estimates follow the audio closely (23 ms at 44.1 kHz).
const PIPE_BLOCK_FRAMES: usize = 1024;
/// Longest `--duration` (s): 30 days.
const MAX_DURATION_S: f64 = 30.0 * 86_400.0;
/// Most delay series per second `--series-rate` accepts (the firmware's PSN_DS_RATE range).
const MAX_SERIES_RATE_HZ: f64 = 50.0;
/// Dropouts logged one by one before the log is limited to one line per period.
const DROPOUT_LOG_BURST: u32 = 10;
/// Seconds of audio between dropout log lines once the burst is used (the counts stay exact).
const DROPOUT_LOG_PERIOD_S: f64 = 5.0;
/// Seconds of audio between the web view's input counters.
const COUNTERS_PERIOD_S: f64 = 0.5;
/// Web view rows per second at most (the page draws one column per row).
const WEB_SERIES_RATE_HZ: f64 = 20.0;

/// Which way the mics face (DISTANCE_SENSOR.orientation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Orientation {
    Forward,
    Right,
    Left,
}

/// Arguments of `propsonar listen`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// `-` to read standard input (a WAV stream, found by its RIFF header, or raw PCM described by
    /// --sample-format, --channels and --rate). Without it: capture from the sound card.
    pub input: Option<PathBuf>,
    /// Sound card to capture from: an id or part of a name from --list-devices (default: the
    /// default input device).
    #[arg(long, conflicts_with = "input")]
    pub device: Option<String>,
    /// List the capture devices and exit.
    #[arg(long)]
    pub list_devices: bool,
    /// Raw PCM sample format on stdin: s16le, s32le or f32le (arecord's S16_LE, S32_LE, FLOAT_LE).
    /// Named so as not to clash with --format, the output format.
    #[arg(long, value_parser = parse_raw_format)]
    pub sample_format: Option<RawFormat>,
    /// Channels of raw PCM on stdin, or to capture (2 to 64; ch0 = front mic, ch1 = rear).
    #[arg(long, value_parser = clap::value_parser!(u16).range(2..=64))]
    pub channels: Option<u16>,
    /// Sample rate (Hz) of raw PCM on stdin, or to capture.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1_000..=1_000_000))]
    pub rate: Option<u32>,
    #[command(flatten)]
    pub estimator: EstimatorArgs,
    /// Send DISTANCE_SENSOR (+ HEARTBEAT, PROPSONAR_STATUS, PROPSONAR_DELAY_SERIES) on this link
    /// (same specs as `run`: serial:DEV:BAUD, udp-client:IP:PORT, ...). Repeatable.
    #[arg(long = "link", value_name = "SPEC")]
    pub links: Vec<String>,
    /// Write no records to stdout (only the links and the web view).
    #[arg(long)]
    pub no_records: bool,
    /// System id of the sensor's messages (the vehicle's, so QGroundControl shows the reading).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub sysid: u8,
    /// Component id of the sensor's messages (158 = MAV_COMP_ID_PERIPHERAL, as the firmware).
    #[arg(long, default_value_t = 158, value_parser = clap::value_parser!(u8).range(1..))]
    pub compid: u8,
    /// Direction the mic axis faces (DISTANCE_SENSOR.orientation).
    #[arg(long, value_enum, default_value_t = Orientation::Forward)]
    pub orientation: Orientation,
    /// PROPSONAR_DELAY_SERIES per second on the links (0 = none, at most 50).
    #[arg(long, default_value_t = 5.0)]
    pub series_rate: f64,
    /// Serve the live web view at this address (e.g. 127.0.0.1:8080).
    #[arg(long, value_name = "ADDR")]
    pub web: Option<SocketAddr>,
    /// Stop after this many seconds of audio (default: until the input ends or Ctrl-C).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
}

fn parse_raw_format(s: &str) -> Result<RawFormat, String> {
    s.parse()
}

/// The checked flags that are not the estimator's.
#[derive(Debug)]
struct Checked {
    raw: Option<RawSpec>,
    duration_s: Option<f64>,
}

fn check(args: &Args) -> Result<Checked, CliError> {
    if let Some(p) = &args.input {
        if p != Path::new("-") {
            return Err(CliError::input(format!(
                "listen reads `-` (standard input) or a sound card; for the file {} use \
                 `propsonar estimate`",
                p.display()
            )));
        }
    }
    if args.duration.is_some_and(|d| !(d > 0.0 && d <= MAX_DURATION_S)) {
        return Err(CliError::input(format!("--duration must be in (0, {MAX_DURATION_S}] s")));
    }
    if !(0.0..=MAX_SERIES_RATE_HZ).contains(&args.series_rate) {
        return Err(CliError::input(format!(
            "--series-rate {} must be in [0, {MAX_SERIES_RATE_HZ}] Hz",
            args.series_rate
        )));
    }
    if args.no_records && args.links.is_empty() && args.web.is_none() {
        return Err(CliError::input("--no-records with no --link and no --web leaves no output"));
    }
    let raw = match (args.sample_format, args.channels, args.rate) {
        (None, None, None) => None,
        (Some(format), Some(ch), Some(rate)) => {
            Some(RawSpec { format, channels: usize::from(ch), sample_rate_hz: rate })
        }
        _ if args.input.is_none() => None,
        _ => {
            return Err(CliError::input(
                "raw PCM on stdin needs all of --sample-format, --channels and --rate",
            ))
        }
    };
    Ok(Checked { raw, duration_s: args.duration })
}

/// Runs `propsonar listen`.
pub fn run(args: Args) -> Result<(), CliError> {
    if args.list_devices {
        return list_devices();
    }
    let checked = check(&args)?;
    let specs = parse_links(&args.links)?;
    let mut source = open_source(&args, &checked)?;
    let name = match &args.input {
        Some(_) => STDIN_NAME.to_string(),
        None => args.device.clone().unwrap_or_else(|| "default capture device".into()),
    };
    let orientation = match args.orientation {
        Orientation::Forward => DistanceSensorConfig::ORIENTATION_FORWARD,
        Orientation::Right => DistanceSensorConfig::ORIENTATION_RIGHT,
        Orientation::Left => DistanceSensorConfig::ORIENTATION_LEFT,
    };
    if let Some(array) = array_geometry(args.estimator.geometry.as_deref()) {
        let distance = DistanceSensorConfig { orientation, ..DistanceSensorConfig::default() };
        return array_run::run(&args, &checked, specs, source, &name, &array, distance);
    }
    if source.channels() < 2 {
        return Err(CliError::input(format!(
            "{name}: {} channel; listen needs 2 (ch0 = front/wall-side mic, ch1 = rear)",
            source.channels()
        )));
    }
    let geometry = load_dsp_geometry(args.estimator.geometry.as_deref())?;
    let config = args.estimator.config(source.sample_rate_hz(), &name)?;
    let mut pipeline = Pipeline::new(&config, &geometry, &name)?;
    let mut records =
        (!args.no_records).then(|| RecordWriter::create(&args.estimator, true)).transpose()?;
    let distance = DistanceSensorConfig {
        min_distance_m: config.min_distance_m,
        max_distance_m: config.max_distance_m,
        orientation,
        ..DistanceSensorConfig::default()
    };
    let mut telemetry = SensorTelemetry::new(
        pipeline.estimator(),
        distance,
        args.sysid,
        args.compid,
        args.series_rate,
    );
    let outputs = Outputs::start(specs, args.web, &name, &config, &geometry)?;
    tracing::info!(
        "listening to {name}: {} ch at {} Hz, {} / {}, frame {} samples{}",
        source.channels(),
        source.sample_rate_hz(),
        config.method,
        config.extraction,
        config.frame_len,
        args.web
            .map(|a| format!(", web view at {}", propsonar_web::page_url(a)))
            .unwrap_or_default()
    );

    let mut stats = Stats::default();
    let mut health = InputHealth::default();
    let web_every = (pipeline.frame_rate_hz() / WEB_SERIES_RATE_HZ).ceil().max(1.0) as u64;
    let fs = f64::from(source.sample_rate_hz());
    let mut failure: Option<CliError> = None;
    let mut next_counters_s = 0.0;
    let mut dropout_log = RateLimit::new(DROPOUT_LOG_BURST, DROPOUT_LOG_PERIOD_S);
    while let Some(chunk) = next_chunk(source.as_mut(), &mut failure) {
        match chunk {
            Chunk::Audio(block) => {
                stats.frames_in += block[0].len() as u64;
                health.level_dbfs = [rms_dbfs(&block[0]), rms_dbfs(&block[1])];
                pipeline.push(&block[0], &block[1], |e, estimator| {
                    stats.estimates += 1;
                    if let Some(Err(err)) = records.as_mut().map(|w| w.write(e)) {
                        failure.get_or_insert(err);
                    }
                    telemetry.on_estimate(e.time_s, &e.estimate, estimator, health, |f| {
                        outputs.send_frame(f, &mut stats);
                    });
                    outputs.publish(e, estimator, stats.estimates % web_every == 0);
                });
            }
            Chunk::Dropout(d) => {
                stats.count(d.kind, d.lost_frames);
                health.dropouts = health.dropouts.saturating_add(1);
                let audio_s = stats.frames_in as f64 / fs;
                if let Some(quiet) = dropout_log.admit(audio_s) {
                    let also = if quiet > 0 {
                        format!("; {quiet} more not logged")
                    } else {
                        String::new()
                    };
                    tracing::warn!(
                        "{name}: {}: {} ({} so far{also})",
                        d.kind,
                        d.detail,
                        stats.dropouts()
                    );
                }
                pipeline.skip(d.lost_frames);
                next_counters_s = 0.0;
            }
            Chunk::End => break,
        }
        let audio_s = stats.frames_in as f64 / fs;
        if let Some(hub) = outputs.hub().filter(|_| audio_s >= next_counters_s) {
            stats.web_lagged = hub.lagged();
            hub.publish(&stats.counters_update());
            next_counters_s = audio_s + COUNTERS_PERIOD_S;
        }
        if failure.is_some()
            || outputs.stopped()
            || checked.duration_s.is_some_and(|d| audio_s >= d)
        {
            break;
        }
    }
    if let Some(hub) = outputs.hub() {
        hub.publish(&stats.counters_update());
    }
    if let Some(Err(err)) = records.map(RecordWriter::finish) {
        failure.get_or_insert(err);
    }
    let audio_s = stats.frames_in as f64 / fs;
    eprintln!("{}", stats.summary(&name, audio_s, pipeline.non_finite_frames()));
    outputs.stop();
    failure.map_or(Ok(()), Err)
}

/// The source's next chunk; None after a read error (a cut-short WAV, a device gone), which goes
/// to `failure`: the run ends with its summary, then the error.
fn next_chunk<'a>(
    source: &'a mut dyn LiveSource,
    failure: &mut Option<CliError>,
) -> Option<Chunk<'a>> {
    match source.next() {
        Ok(chunk) => Some(chunk),
        Err(e) => {
            *failure = Some(CliError::input(e));
            None
        }
    }
}

/// Lets the first `burst` events through, then one per `period_s` (of audio time), and says how
/// many it held back.
#[derive(Debug)]
struct RateLimit {
    burst: u32,
    period_s: f64,
    next_s: f64,
    held_back: u64,
}

impl RateLimit {
    fn new(burst: u32, period_s: f64) -> Self {
        Self { burst, period_s, next_s: 0.0, held_back: 0 }
    }

    /// Whether an event at `now_s` is let through, with the events held back since the last one.
    fn admit(&mut self, now_s: f64) -> Option<u64> {
        if self.burst > 0 {
            self.burst -= 1;
            self.next_s = now_s + self.period_s;
            return Some(0);
        }
        if now_s >= self.next_s {
            self.next_s = now_s + self.period_s;
            return Some(std::mem::take(&mut self.held_back));
        }
        self.held_back += 1;
        None
    }
}

/// RMS level of `samples` in dBFS (-inf for silence).
fn rms_dbfs(samples: &[f32]) -> f32 {
    let n = samples.len().max(1) as f64;
    let mean_square = samples.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / n;
    (10.0 * mean_square.log10()) as f32
}

/// What the run counted; the summary line and the web view's input table.
#[derive(Debug, Default)]
struct Stats {
    frames_in: u64,
    estimates: u64,
    stalls: u64,
    overruns: u64,
    stream_errors: u64,
    lost_frames: u64,
    frames_sent: u64,
    web_lagged: u64,
}

impl Stats {
    fn count(&mut self, kind: DropoutKind, lost_frames: u64) {
        match kind {
            DropoutKind::Stall => self.stalls += 1,
            DropoutKind::Overrun => self.overruns += 1,
            DropoutKind::StreamError => self.stream_errors += 1,
        }
        self.lost_frames += lost_frames;
    }

    fn dropouts(&self) -> u64 {
        self.stalls + self.overruns + self.stream_errors
    }

    fn counters_update(&self) -> Update {
        let counters = [
            ("audio frames", self.frames_in),
            ("estimates", self.estimates),
            ("stalls", self.stalls),
            ("overruns", self.overruns),
            ("stream errors", self.stream_errors),
            ("frames lost", self.lost_frames),
            ("MAVLink frames sent", self.frames_sent),
            ("web updates lost by slow pages", self.web_lagged),
        ];
        Update::Counters { counters: counters.map(|(k, v)| (k.to_string(), v)).to_vec() }
    }

    /// The line the run ends with.
    fn summary(&self, name: &str, audio_s: f64, non_finite_frames: usize) -> String {
        format!(
            "listen: {name}: {audio_s:.2} s of audio, {} estimates, {} dropouts ({} stalls, {} \
             overruns, {} stream errors, {} frames lost), {non_finite_frames} frames with NaN or \
             infinite samples, {} MAVLink frames sent",
            self.estimates,
            self.dropouts(),
            self.stalls,
            self.overruns,
            self.stream_errors,
            self.lost_frames,
            self.frames_sent
        )
    }
}

/// Where the estimates go besides the records: MAVLink links (through a router) and the web view.
struct Outputs {
    runtime: tokio::runtime::Runtime,
    router: Option<propsonar_router::Router>,
    /// Frames towards the router; None without `--link`.
    tx: Option<tokio::sync::mpsc::Sender<Vec<u8>>>,
    web: Option<super::web::WebView>,
    web_rows: RowLags,
    /// The router going away ends the run (Ctrl-C ends the process: no handler is installed,
    /// so a read blocked on a quiet pipe cannot keep it alive).
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Outputs {
    /// Starts the router with `specs` and the web view at `web`, if any (a link or address that
    /// cannot be used is bad input).
    fn start(
        specs: Vec<propsonar_router::link::LinkSpec>,
        web: Option<SocketAddr>,
        name: &str,
        config: &propsonar_dsp::EstimatorConfig,
        geometry: &propsonar_dsp::Geometry,
    ) -> Result<Self, CliError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|e| CliError::Runtime(e.into()))?;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let web_rows = RowLags::new(config, geometry);
        let mut outputs = Outputs { runtime, router: None, tx: None, web: None, web_rows, stop };
        if specs.is_empty() && web.is_none() {
            return Ok(outputs);
        }
        let has_links = !specs.is_empty();
        let source = Update::Source { name: name.to_string() };
        let started = outputs.runtime.block_on(async {
            let (router, internal) = super::router_with_internal_link(specs, "listen").await?;
            let propsonar_router::InternalLink { tx, mut rx, .. } = internal;
            // Frames routed to the sensor (requests from a ground station) are not served.
            tokio::spawn(async move { while rx.recv().await.is_some() {} });
            let web_view = match web {
                Some(addr) => {
                    let handle = router.handle();
                    Some(super::web::start(addr, &handle, Hub::new(), source, None).await?)
                }
                None => None,
            };
            Ok::<_, CliError>((router, tx, web_view))
        })?;
        let (router, tx, web_view) = started;
        outputs.router = Some(router);
        outputs.tx = has_links.then_some(tx);
        outputs.web = web_view;
        Ok(outputs)
    }

    /// Queues one MAVLink frame towards the links (waits for room: the router drains its input
    /// promptly and drops per link, so this only waits when the process is overloaded).
    fn send_frame(&self, frame: &[u8], stats: &mut Stats) {
        if let Some(tx) = &self.tx {
            if tx.blocking_send(frame.to_vec()).is_ok() {
                stats.frames_sent += 1;
            } else {
                self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        }
    }

    /// Publishes one estimate, and with `with_row` its delay series as a heatmap row.
    fn publish(
        &self,
        e: &super::pipeline::TimedEstimate,
        estimator: &propsonar_dsp::Estimator<propsonar_dsp::RustFft>,
        with_row: bool,
    ) {
        let Some(hub) = self.hub() else { return };
        let est = &e.estimate;
        hub.publish(&Update::Estimate {
            time_s: e.time_s,
            distance_m: f64::from(est.distance_m),
            delay_s: f64::from(est.delay_s),
            quality: est.quality,
            detected: est.detected,
        });
        if with_row {
            hub.publish(&self.web_rows.row(e.time_s, estimator.delay_series()));
        }
    }

    fn hub(&self) -> Option<&Hub> {
        self.web.as_ref().map(|w| &w.hub)
    }

    /// The router is gone.
    fn stopped(&self) -> bool {
        self.stop.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Closes the links (the router logs its final counters) and the web view.
    fn stop(self) {
        let Outputs { runtime, router, tx, web, .. } = self;
        drop(tx);
        runtime.block_on(async {
            if let Some(router) = router {
                router.shutdown().await;
            }
        });
        if let Some(web) = web {
            web.stop();
        }
        runtime.shutdown_timeout(Duration::from_secs(1));
    }
}

/// Opens standard input or the sound card.
fn open_source(args: &Args, checked: &Checked) -> Result<Box<dyn LiveSource>, CliError> {
    if args.input.is_none() {
        return open_device(args);
    }
    let (source, kind) =
        PipeSource::open(std::io::stdin(), STDIN_NAME, checked.raw, PIPE_BLOCK_FRAMES)
            .map_err(CliError::input)?;
    if kind == PipeKind::Wav && checked.raw.is_some() {
        tracing::warn!("{STDIN_NAME} is a WAV: --sample-format, --channels and --rate are ignored");
    }
    Ok(Box::new(source))
}

#[cfg(feature = "live-audio")]
fn open_device(args: &Args) -> Result<Box<dyn LiveSource>, CliError> {
    let device = propsonar_audio::device::DeviceSource::open(
        args.device.as_deref(),
        args.channels,
        args.rate,
    )
    .map_err(CliError::input)?;
    tracing::info!("capturing from {}", device.name);
    Ok(Box::new(device))
}

#[cfg(not(feature = "live-audio"))]
fn open_device(_: &Args) -> Result<Box<dyn LiveSource>, CliError> {
    Err(no_sound_card_support())
}

#[cfg(not(feature = "live-audio"))]
fn no_sound_card_support() -> CliError {
    CliError::input(
        "this propsonar was built without sound-card support (feature `live-audio`); pipe the \
         audio into `propsonar listen -`",
    )
}

/// `--list-devices`: one line per capture device (`*` marks the default); a machine without a
/// sound card gets a message saying so.
#[cfg(feature = "live-audio")]
fn list_devices() -> Result<(), CliError> {
    let devices = propsonar_audio::device::list_devices()
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("listing capture devices: {e}")))?;
    if devices.is_empty() {
        eprintln!(
            "no capture devices found (no sound card, or ALSA sees none: `arecord -l` lists \
             what ALSA sees); `propsonar listen -` reads audio piped in instead"
        );
    }
    for d in devices {
        let config = d
            .default_config
            .map(|(ch, rate)| format!("{ch} ch, {rate} Hz"))
            .unwrap_or_else(|| "no default config".into());
        let mark = if d.is_default { '*' } else { ' ' };
        println!("{mark} {}\t{}\t{config}", d.id, d.description);
    }
    Ok(())
}

#[cfg(not(feature = "live-audio"))]
fn list_devices() -> Result<(), CliError> {
    Err(no_sound_card_support())
}

#[cfg(test)]
mod tests {
    use super::RateLimit;

    #[test]
    fn dropout_logs_are_limited_after_a_burst_and_say_what_they_held_back() {
        let mut limit = RateLimit::new(3, 5.0);
        let admitted: Vec<Option<u64>> = (0..10).map(|k| limit.admit(f64::from(k) * 0.1)).collect();
        assert_eq!(&admitted[..3], &[Some(0), Some(0), Some(0)]);
        assert!(admitted[3..].iter().all(Option::is_none));
        assert_eq!(limit.admit(5.3), Some(7), "one line per period, with the count held back");
        assert_eq!(limit.admit(5.4), None);
    }
}
