//! The firmware application: audio slots, received bytes and time in; MAVLink bytes per port, the
//! LED and persistence/reboot requests out. Owns the estimator, the parameters and the schedules;
//! the board only moves data (see main.rs). Everything here runs and is tested on the host.

use core::mem::MaybeUninit;
use propsonar_dialect::commands::{classify, CommandRefusal, SensorCommand};
use propsonar_dialect::propsonar::{
    MavCmd, MavResult, MavState, COMMAND_LONG_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};
use propsonar_dialect::{DecodedFrame, Decoder, FrameBuf, FrameWriter, MessageData, MAX_FRAME_LEN};

use propsonar_dsp::{Estimate, Estimator, Method, MicroFft};
use propsonar_time::{Duration, Instant};

use crate::audio::{FrameAssembler, FrameLevels, SILENCE_DBFS};
use crate::calibration::{self, Calibration};
use crate::led::{LedState, CLIP_HOLD, NO_AUDIO_TIMEOUT};
use crate::params::{cal_state, idx, Applies, Params, PARAM_COUNT};
use crate::storage::{self, CalibrationMeta, STORE_CAPACITY};
use crate::telemetry::{self, PROGRESS_NONE};
use crate::tx_queue::TxQueue;
use crate::wire::{InMessage, OutMessage};

/// Largest frame the firmware runs (keeps the estimator's state under 128 KiB, dsp's docs).
pub const MAX_FRAME: usize = 2048;
/// The estimator as the firmware builds it: microfft backend, frames up to MAX_FRAME.
pub type FirmwareEstimator = Estimator<MicroFft, MAX_FRAME>;
/// The Teensy's audio clock: teensy4-bsp's PLL4 setting (24 MHz x (28 + 2348/10000) / 4 / 15 =
/// 11 293 920 Hz MCLK) over 256 (MCLK = 256 fs).
pub const TEENSY_SAMPLE_RATE_HZ: f32 = 44_116.875;
/// HEARTBEAT rate (MAVLink: every component, 1 Hz).
pub const HEARTBEAT_RATE_HZ: f32 = 1.0;
/// Quiet time after the last PARAM_SET before the parameters are written to flash (one write
/// for a burst of sets, as QGC sends them).
pub const PERSIST_DEBOUNCE: Duration = Duration::from_millis(500);
/// Parameters sent per `poll` while answering PARAM_REQUEST_LIST (keeps the queue from
/// overflowing: ~0.4 kB per poll).
const PARAM_BURST: usize = 10;
/// PARAM_REQUEST_READ.param_index that means "look up by name".
const PARAM_INDEX_BY_NAME: i16 = -1;
/// MAV_COMP_ID_ALL / broadcast system.
const BROADCAST: u8 = 0;
/// Firmware version reported in AUTOPILOT_VERSION.
const VERSION: (u8, u8, u8) = (0, 1, 0);

/// What the board tells the app about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardInfo {
    pub sample_rate_hz: f32,
}

impl BoardInfo {
    pub fn teensy40(sample_rate_hz: f32) -> Self {
        BoardInfo { sample_rate_hz }
    }
}

/// The two serial ports; every message goes out on both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    /// LPUART6 (Serial1, pins 0/1) to the autopilot's TELEM port.
    Telem = 0,
    /// USB CDC serial.
    Usb = 1,
}

/// A periodic message: due when `now` reaches `next` (the first one at the first poll).
#[derive(Debug, Clone, Copy, Default)]
struct Every {
    next: Instant,
}

impl Every {
    /// Whether the message is due at `now` at `rate_hz` (never at a rate of zero or below);
    /// if so, the next one is scheduled.
    fn due(&mut self, now: Instant, rate_hz: f32) -> bool {
        if rate_hz.is_nan() || rate_hz <= 0.0 || now < self.next {
            return false;
        }
        // Whole microseconds, as MAVLink's message intervals: f32 and u32 arithmetic, which the
        // Cortex-M7 does in hardware. `as` saturates: a vanishing rate gives the longest period.
        let period = Duration::from_micros(u64::from((1e6 / rate_hz) as u32));
        // Keep the phase unless we fell behind by more than a period.
        let next = self.next + period;
        self.next = if now >= next { now + period } else { next };
        true
    }

    /// When [`Every::due`] will next say yes at `rate_hz` (`None`: never).
    fn timeout(&self, rate_hz: f32) -> Option<Instant> {
        (rate_hz > 0.0).then_some(self.next)
    }
}

pub struct App<'e> {
    board: BoardInfo,
    params: Params,
    /// In storage the caller provides (see [`App::new`]): it is the one large part.
    estimator: &'e mut FirmwareEstimator,
    /// Frame length and method in use (changed parameters apply after a reboot).
    frame_len: usize,
    method: Method,
    assembler: FrameAssembler,
    calibration: Calibration,
    calibration_requester: Option<(u8, u8)>,
    calibration_reported: u8,
    /// The baseline in use (persisted with the parameters), `baseline_len` values.
    baseline: [f32; calibration::MAX_SERIES_LEN],
    baseline_len: usize,
    writer: FrameWriter,
    tx: [TxQueue; 2],
    rx: [Decoder<InMessage>; 2],
    last: Option<Estimate>,
    levels: FrameLevels,
    clip_total: [u32; 2],
    clipped_since_status: bool,
    last_sound: Option<Instant>,
    last_clip: Option<Instant>,
    heartbeat: Every,
    status: Every,
    series: Every,
    series_sequence: u16,
    estimates_since_status: u32,
    last_status: Option<Instant>,
    estimate_rate_hz: f32,
    param_stream: Option<usize>,
    dirty_since: Option<Instant>,
    persist_image: [u8; STORE_CAPACITY],
    persist_pending: Option<usize>,
    persist_failures: u32,
    reboot_requested: bool,
    refused_senders: u32,
    dma_overruns: u32,
    cpu_load_permille: u16,
    /// The latest time the board passed in.
    now: Instant,
}

impl core::fmt::Debug for App<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("App")
            .field("params", &self.params)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl<'e> App<'e> {
    /// Starts from the persisted record (`stored`: the flash contents; anything invalid means
    /// defaults). Never fails: stored parameters the estimator refuses fall back to defaults.
    ///
    /// The estimator (~115 KiB) is built straight into `estimator_slot`, so it is never copied
    /// around on the way: on the board the slot is in main's frame, next to the app (~45 KiB).
    pub fn new(
        board: BoardInfo,
        stored: &[u8],
        estimator_slot: &'e mut MaybeUninit<FirmwareEstimator>,
    ) -> Self {
        let mut params = Params::default();
        let mut baseline = [0.0; calibration::MAX_SERIES_LEN];
        let mut baseline_len = 0;
        let mut baseline_meta = None;
        if let Ok(record) = storage::decode(stored) {
            params.load(record.params());
            baseline_len = record.calibration_into(&mut baseline);
            baseline_meta = record.calibration_meta();
        }
        if !estimator_fits(&params, board.sample_rate_hz) {
            params = Params::default();
            baseline_len = 0;
        }
        let estimator = build_into(estimator_slot, &params, board.sample_rate_hz);
        let (frame_len, hop_len, method) = {
            let c = estimator.config();
            (c.frame_len, c.hop_len, c.method)
        };
        let writer = FrameWriter::new(params.sysid(), params.compid());
        let mut app = App {
            board,
            params,
            estimator,
            frame_len,
            method,
            assembler: FrameAssembler::new(frame_len, hop_len),
            calibration: Calibration::default(),
            calibration_requester: None,
            calibration_reported: 0,
            baseline,
            baseline_len,
            writer,
            tx: [TxQueue::new(), TxQueue::new()],
            rx: [Decoder::default(), Decoder::default()],
            last: None,
            levels: FrameLevels { rms_dbfs: [SILENCE_DBFS; 2], clipped: [0; 2] },
            clip_total: [0; 2],
            clipped_since_status: false,
            last_sound: None,
            last_clip: None,
            heartbeat: Every::default(),
            status: Every::default(),
            series: Every::default(),
            series_sequence: 0,
            estimates_since_status: 0,
            last_status: None,
            estimate_rate_hz: 0.0,
            param_stream: None,
            dirty_since: None,
            persist_image: [0; STORE_CAPACITY],
            persist_pending: None,
            persist_failures: 0,
            reboot_requested: false,
            refused_senders: 0,
            dma_overruns: 0,
            cpu_load_permille: 0,
            now: Instant::ZERO,
        };
        let usable =
            baseline_meta.is_some_and(|m| m == app.calibration_meta()) && app.baseline_len > 0;
        if usable {
            app.apply_baseline();
        } else {
            app.baseline_len = 0;
        }
        let state = if app.estimator.has_baseline() { cal_state::DONE } else { cal_state::NONE };
        let _ = app.params.set_internal(idx::CAL_STATE, state);
        app
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    pub fn estimator(&self) -> &FirmwareEstimator {
        self.estimator
    }

    pub fn last_estimate(&self) -> Option<Estimate> {
        self.last
    }

    /// TELEM baud from the parameters (applied by the board at boot).
    pub fn telem_baud(&self) -> u32 {
        self.params.baud()
    }

    pub fn has_calibration(&self) -> bool {
        self.estimator.has_baseline()
    }

    /// Estimates per second the running config gives.
    pub fn estimate_rate_hz(&self) -> f32 {
        self.board.sample_rate_hz / self.estimator.config().hop_len as f32
    }

    /// Writes that failed (the board's flash reported an error) since boot.
    pub fn persist_failures(&self) -> u32 {
        self.persist_failures
    }

    pub fn tx_queue(&mut self, port: Port) -> &mut TxQueue {
        &mut self.tx[port as usize]
    }

    /// Interleaved (front, rear) I2S slots of one DMA block, received at `now`.
    pub fn on_audio(&mut self, now: Instant, slots: &[u32]) {
        self.now = now;
        // Frames complete inside the assembler's callback; they are collected and handled after
        // it (a DMA block of 1024 frames completes at most 2 estimator frames at hop >= 512).
        let mut done: heapless::Vec<(Estimate, FrameLevels), 8> = heapless::Vec::new();
        let mut mean_ready = None;
        let mut silent_during_calibration = false;
        let App { assembler, estimator, calibration, baseline, .. } = self;
        assembler.push_slots(slots, |front, rear, levels| {
            let Ok(est) = estimator.process_frame(front, rear) else { return };
            if calibration.is_running() {
                if levels.rms_dbfs.iter().all(|&l| l <= SILENCE_DBFS) {
                    silent_during_calibration = true;
                } else if let Some(mean) = calibration.on_series(estimator.delay_series()) {
                    baseline[..mean.len()].copy_from_slice(mean);
                    mean_ready = Some(mean.len());
                }
            }
            let _ = done.push((est, levels));
        });
        if silent_during_calibration {
            self.calibration.cancel();
            self.finish_calibration(false);
        } else if let Some(len) = mean_ready {
            self.baseline_len = len;
            self.apply_baseline();
            self.finish_calibration(self.estimator.has_baseline());
        } else if self.calibration.is_running() {
            self.report_calibration_progress();
        }
        for (est, levels) in done {
            self.on_estimate(now, est, levels);
        }
    }

    /// Half buffers the DMA filled while nobody took them: the next frame must not span the gap.
    pub fn on_audio_overrun(&mut self, lost_blocks: u32) {
        self.dma_overruns = self.dma_overruns.wrapping_add(lost_blocks);
        self.assembler.reset();
    }

    /// Estimator CPU load measured by the board (0..1000, as SYS_STATUS.load).
    pub fn set_cpu_load(&mut self, permille: u16) {
        self.cpu_load_permille = permille.min(1000);
    }

    fn on_estimate(&mut self, now: Instant, est: Estimate, levels: FrameLevels) {
        self.last = Some(est);
        self.levels = levels;
        for (total, &c) in self.clip_total.iter_mut().zip(levels.clipped.iter()) {
            *total = total.wrapping_add(c);
        }
        if levels.clipped.iter().any(|&c| c > 0) {
            self.last_clip = Some(now);
            self.clipped_since_status = true;
        }
        if levels.rms_dbfs.iter().any(|&l| l > SILENCE_DBFS) {
            self.last_sound = Some(now);
        }
        self.estimates_since_status += 1;
        // full resolution first, so a companion never uses the centimetre copy as well
        let full = telemetry::full_range(&self.params, &est, now);
        self.send(&full);
        let msg = telemetry::distance_sensor(&self.params, &est, now);
        self.send(&msg);
    }

    /// Bytes received on `port`. Malformed frames, frames for others and unknown messages are
    /// dropped (and counted by the port's decoder).
    pub fn on_bytes(&mut self, now: Instant, port: Port, bytes: &[u8]) {
        self.now = now;
        // The decoder borrows the input while it yields frames; collect, then handle. A frame is
        // at least 8 bytes, so a 64-byte chunk completes at most 8 (plus one buffered before).
        for chunk in bytes.chunks(64) {
            let mut frames: heapless::Vec<DecodedFrame<InMessage>, 9> = heapless::Vec::new();
            for frame in self.rx[port as usize].feed(chunk).flatten() {
                let _ = frames.push(frame);
            }
            for f in &frames {
                self.handle_frame(f);
            }
        }
    }

    /// The decoder's counters of `port` (frames, bad CRC, unknown, ...).
    pub fn decoder_stats(&self, port: Port) -> propsonar_dialect::DecoderStats {
        self.rx[port as usize].stats()
    }

    /// Periodic work: heartbeat, status, delay series, parameter streaming, persistence.
    /// Nothing is due before [`App::poll_timeout`]. Not inlined: the board calls it once per
    /// pass, and keeping it out of callers keeps their (the estimator's) code as it is.
    #[inline(never)]
    pub fn poll(&mut self, now: Instant) {
        self.now = now;
        if self.heartbeat.due(now, HEARTBEAT_RATE_HZ) {
            let hb = telemetry::heartbeat(self.mav_state());
            self.send(&hb);
        }
        if self.status.due(now, self.params.status_rate_hz()) {
            self.send_status(now);
        }
        if self.series.due(now, self.series_rate_hz()) {
            self.send_delay_series(now);
        }
        if let Some(next) = self.param_stream {
            let end = (next + PARAM_BURST).min(PARAM_COUNT);
            for i in next..end {
                self.send_param(i);
            }
            self.param_stream = (end < PARAM_COUNT).then_some(end);
        }
        if self.persist_timeout().is_some_and(|t| now >= t) {
            self.prepare_persist();
        }
    }

    /// The earliest instant at which [`App::poll`] has something to do (a HEARTBEAT, a status,
    /// a delay series, parameters to stream, a record to persist): a board may sleep until then
    /// or the next interrupt. An instant not after the latest `now` means "poll now". Never
    /// `None` while the heartbeat runs; input (`on_audio`, `on_bytes`) can make it earlier.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let streaming = self.param_stream.map(|_| self.now);
        [
            self.heartbeat.timeout(HEARTBEAT_RATE_HZ),
            self.status.timeout(self.params.status_rate_hz()),
            self.series.timeout(self.series_rate_hz()),
            streaming,
            self.persist_timeout(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// The delay series streams once there is an estimate to take it from.
    fn series_rate_hz(&self) -> f32 {
        if self.last.is_some() {
            self.params.series_rate_hz()
        } else {
            0.0
        }
    }

    /// When the parameters are to be written: a debounce period after the last change, or at
    /// once before a commanded reboot; `None` while a write is under way or nothing changed.
    fn persist_timeout(&self) -> Option<Instant> {
        let since = self.dirty_since.filter(|_| self.persist_pending.is_none())?;
        Some(if self.reboot_requested { self.now } else { since + PERSIST_DEBOUNCE })
    }

    /// The LED state at `now`.
    pub fn led_state(&self, now: Instant) -> LedState {
        let recent = |t: Option<Instant>, window: Duration| t.is_some_and(|t| now - t <= window);
        match self.last_sound {
            None if now.since_epoch() < NO_AUDIO_TIMEOUT => LedState::Booting,
            None => LedState::NoAudio,
            Some(_) if !recent(self.last_sound, NO_AUDIO_TIMEOUT) => LedState::NoAudio,
            Some(_) if recent(self.last_clip, CLIP_HOLD) => LedState::Clipping,
            Some(_) => LedState::Running,
        }
    }

    pub fn led_on(&self, now: Instant) -> bool {
        self.led_state(now).is_on(now)
    }

    /// The record to write to flash, once per burst of changes; answer with
    /// [`App::on_persisted`].
    pub fn take_persist_request(&mut self) -> Option<&[u8]> {
        let len = self.persist_pending?;
        Some(&self.persist_image[..len])
    }

    pub fn on_persisted(&mut self, ok: bool) {
        self.persist_pending = None;
        if ok {
            self.dirty_since = None;
        } else {
            self.persist_failures = self.persist_failures.wrapping_add(1);
            // Try again after another debounce period.
            self.dirty_since = Some(self.now);
        }
    }

    /// True once a reboot was commanded and nothing is left to persist (or persisting failed
    /// repeatedly: a reboot must not be held hostage by a broken flash).
    pub fn take_reboot_request(&mut self) -> bool {
        let nothing_pending = self.dirty_since.is_none() && self.persist_pending.is_none();
        self.reboot_requested && (nothing_pending || self.persist_failures >= 3)
    }

    fn mav_state(&self) -> MavState {
        match self.led_state(self.now) {
            LedState::Booting => MavState::MAV_STATE_BOOT,
            LedState::NoAudio => MavState::MAV_STATE_CRITICAL,
            LedState::Running | LedState::Clipping => MavState::MAV_STATE_ACTIVE,
        }
    }

    fn mark_dirty(&mut self) {
        self.dirty_since = Some(self.now);
    }

    fn prepare_persist(&mut self) {
        let meta = self.calibration_meta();
        let cal = (self.baseline_len > 0 && self.estimator.has_baseline())
            .then_some((meta, &self.baseline[..self.baseline_len]));
        match storage::encode(self.params.iter(), cal, &mut self.persist_image) {
            Ok(len) => self.persist_pending = Some(len),
            Err(_) => {
                // Cannot happen with the table's size (tested); never retry a record that
                // does not fit.
                self.persist_failures = self.persist_failures.wrapping_add(1);
                self.dirty_since = None;
            }
        }
    }

    fn calibration_meta(&self) -> CalibrationMeta {
        let c = self.estimator.config();
        CalibrationMeta {
            frame_len: c.frame_len as u16,
            method: telemetry::method_code(c.method),
            sample_rate_hz: c.sample_rate_hz,
        }
    }

    fn apply_baseline(&mut self) {
        if self.estimator.set_baseline(&self.baseline[..self.baseline_len]).is_err() {
            self.baseline_len = 0;
            self.estimator.clear_baseline();
        }
    }

    fn send(&mut self, msg: &OutMessage) {
        let mut buf: FrameBuf = [0; MAX_FRAME_LEN];
        if let Ok(frame) = self.writer.write(msg, &mut buf) {
            for q in &mut self.tx {
                q.push_frame(frame);
            }
        }
    }

    fn send_status(&mut self, now: Instant) {
        if let Some(t) = self.last_status {
            let elapsed_s = (now - t).as_secs_f32();
            if elapsed_s > 0.0 {
                self.estimate_rate_hz = self.estimates_since_status as f32 / elapsed_s;
            }
        }
        self.estimates_since_status = 0;
        self.last_status = Some(now);
        let st = telemetry::status(&telemetry::StatusInputs {
            now,
            sample_rate_hz: self.board.sample_rate_hz,
            estimate_rate_hz: self.estimate_rate_hz,
            estimator: self.estimator,
            last: self.last,
            levels: self.levels,
            clip_total: self.clip_total,
            clipped: self.clipped_since_status,
            calibrating: self.calibration.is_running(),
            streaming_series: self.params.series_rate_hz() > 0.0,
            cpu_load_permille: self.cpu_load_permille,
            dma_overruns: self.dma_overruns,
        });
        self.clipped_since_status = false;
        self.send(&st);
    }

    fn send_delay_series(&mut self, now: Instant) {
        let mut msgs: heapless::Vec<OutMessage, 32> = heapless::Vec::new();
        for slice in telemetry::delay_series(
            &self.params,
            self.estimator,
            self.board.sample_rate_hz,
            self.series_sequence,
            now,
        ) {
            let _ = msgs.push(OutMessage::PROPSONAR_DELAY_SERIES(slice));
        }
        self.series_sequence = self.series_sequence.wrapping_add(1);
        for m in &msgs {
            self.send(m);
        }
    }

    fn for_us(&self, target_system: u8, target_component: u8, allow_broadcast: bool) -> bool {
        let system =
            target_system == self.params.sysid() || (allow_broadcast && target_system == BROADCAST);
        let component = target_component == self.writer.component_id
            || (allow_broadcast && target_component == BROADCAST);
        system && component
    }

    fn handle_frame(&mut self, f: &DecodedFrame<InMessage>) {
        // Our own frames coming back (a wiring loop, a router echo) are not commands.
        let sender = (f.header.system_id as u8, f.header.component_id);
        if sender == (self.writer.system_id, self.writer.component_id) {
            return;
        }
        match &f.message {
            InMessage::PARAM_REQUEST_LIST(m) => {
                if self.for_us(m.target_system, m.target_component, true) {
                    self.param_stream = Some(0);
                }
            }
            InMessage::PARAM_REQUEST_READ(m) => self.on_param_read(m),
            InMessage::PARAM_SET(m) => {
                if self.allowed(sender) {
                    self.on_param_set(m);
                }
            }
            InMessage::COMMAND_LONG(m) => self.on_command(sender, m),
        }
    }

    /// Senders that may change the sensor (PSN_SYSID's system and PSN_CMD_SYSID); others are
    /// counted and answered with nothing (PARAM_SET) or DENIED (commands).
    fn allowed(&mut self, sender: (u8, u8)) -> bool {
        let ok = self.params.command_allowed_from(sender.0);
        if !ok {
            self.refused_senders = self.refused_senders.wrapping_add(1);
        }
        ok
    }

    /// PARAM_SET and commands refused because of their sender, since boot.
    pub fn refused_senders(&self) -> u32 {
        self.refused_senders
    }

    fn on_param_read(&mut self, m: &PARAM_REQUEST_READ_DATA) {
        if !self.for_us(m.target_system, m.target_component, true) {
            return;
        }
        let index = if m.param_index == PARAM_INDEX_BY_NAME {
            m.param_id.to_str().ok().and_then(Params::index_of)
        } else {
            usize::try_from(m.param_index).ok().filter(|&i| i < PARAM_COUNT)
        };
        if let Some(i) = index {
            self.send_param(i);
        }
    }

    fn on_param_set(&mut self, m: &PARAM_SET_DATA) {
        if !self.for_us(m.target_system, m.target_component, false) {
            return;
        }
        // Unknown names get no answer (MAVLink parameter protocol).
        let Some(i) = m.param_id.to_str().ok().and_then(Params::index_of) else { return };
        let Some(def) = Params::def(i) else { return };
        let old = self.params.clone();
        let keep = match def.decode_set(m.param_value).map(|v| self.params.set(i, v)) {
            Some(Ok(Applies::Estimator)) => self.rebuild_estimator(),
            // A frame length or method for the next boot must give an estimator then (e.g. no
            // 4096-sample frames: the firmware's estimator holds 2048).
            Some(Ok(Applies::Reboot)) => estimator_fits(&self.params, self.board.sample_rate_hz),
            _ => true,
        };
        if !keep {
            self.params = old.clone();
        }
        if self.params != old {
            self.mark_dirty();
        }
        self.send_param(i);
    }

    /// Rebuilds the estimator for the current parameters (frame length and method stay until a
    /// reboot); false, with nothing changed, if the estimator refuses them. The calibration is
    /// kept: it depends on frame length and method only.
    fn rebuild_estimator(&mut self) -> bool {
        let config = self.params.estimator_config_with(
            self.board.sample_rate_hz,
            self.frame_len,
            self.method,
        );
        if !replace(self.estimator, config, &self.params.geometry()) {
            return false;
        }
        let hop = self.estimator.config().hop_len;
        if self.baseline_len > 0 {
            self.apply_baseline();
        }
        self.assembler = FrameAssembler::new(self.frame_len, hop);
        self.last = None;
        true
    }

    fn send_param(&mut self, i: usize) {
        if let Some(msg) = telemetry::param_value(&self.params, i) {
            self.send(&msg);
        }
    }

    fn ack(&mut self, command: MavCmd, result: MavResult, progress: u8, to: (u8, u8)) {
        let msg = telemetry::command_ack(command, result, progress, to);
        self.send(&msg);
    }

    fn on_command(&mut self, from: (u8, u8), m: &COMMAND_LONG_DATA) {
        let result = match classify(m, self.writer.system_id, self.writer.component_id) {
            Err(CommandRefusal::NotForUs) => return,
            Err(CommandRefusal::Unsupported) => MavResult::MAV_RESULT_UNSUPPORTED,
            Err(CommandRefusal::BadParams) => MavResult::MAV_RESULT_DENIED,
            Ok(SensorCommand::Reboot | SensorCommand::CalibrateFreeField)
                if !self.allowed(from) =>
            {
                MavResult::MAV_RESULT_DENIED
            }
            Ok(SensorCommand::Reboot) => {
                self.reboot_requested = true;
                MavResult::MAV_RESULT_ACCEPTED
            }
            Ok(SensorCommand::CalibrateFreeField) => {
                self.start_calibration(from);
                MavResult::MAV_RESULT_IN_PROGRESS
            }
            Ok(SensorCommand::SetMessageInterval { msg_id, interval_us }) => {
                self.set_interval(msg_id, interval_us)
            }
            Ok(SensorCommand::RequestMessage { msg_id }) => self.request_message(msg_id),
        };
        let progress = if result == MavResult::MAV_RESULT_IN_PROGRESS { 0 } else { PROGRESS_NONE };
        self.ack(m.command, result, progress, from);
    }

    fn start_calibration(&mut self, from: (u8, u8)) {
        self.estimator.clear_baseline();
        self.estimator.reset();
        self.assembler.reset();
        let settle = self.estimator.config().csd_frames as u32 + calibration::SETTLE_EXTRA_FRAMES;
        self.calibration.start(settle, calibration::DEFAULT_FRAMES);
        self.calibration_requester = Some(from);
        self.calibration_reported = 0;
        let _ = self.params.set_internal(idx::CAL_STATE, cal_state::RUNNING);
    }

    fn report_calibration_progress(&mut self) {
        // An IN_PROGRESS ack per 10 % (MAVLink command protocol: progress in percent).
        let p = self.calibration.progress_percent();
        if let Some(to) = self.calibration_requester {
            if p / 10 > self.calibration_reported / 10 && p < 100 {
                self.calibration_reported = p;
                self.ack(
                    MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION,
                    MavResult::MAV_RESULT_IN_PROGRESS,
                    p,
                    to,
                );
            }
        }
    }

    /// Ends a calibration. A failed one leaves no calibration in use, and none stored (the
    /// previous one was replaced by the request), so a reboot does not bring an old one back.
    fn finish_calibration(&mut self, ok: bool) {
        let state = if ok { cal_state::DONE } else { cal_state::FAILED };
        let _ = self.params.set_internal(idx::CAL_STATE, state);
        if !ok {
            self.baseline_len = 0;
            self.estimator.clear_baseline();
        }
        self.mark_dirty();
        if let Some(to) = self.calibration_requester.take() {
            let result =
                if ok { MavResult::MAV_RESULT_ACCEPTED } else { MavResult::MAV_RESULT_FAILED };
            self.ack(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, result, PROGRESS_NONE, to);
        }
    }

    fn set_interval(&mut self, msg_id: u32, interval_us: f32) -> MavResult {
        use propsonar_dialect::propsonar::{
            DISTANCE_SENSOR_DATA, PROPSONAR_DELAY_SERIES_DATA, PROPSONAR_STATUS_DATA,
        };
        let index = match msg_id {
            DISTANCE_SENSOR_DATA::ID => idx::RATE_HZ,
            PROPSONAR_STATUS_DATA::ID => idx::STATUS_RATE_HZ,
            PROPSONAR_DELAY_SERIES_DATA::ID => idx::DS_RATE_HZ,
            _ => return MavResult::MAV_RESULT_DENIED,
        };
        let Some(def) = Params::def(index) else { return MavResult::MAV_RESULT_DENIED };
        let old = self.params.clone();
        let ok = if interval_us == propsonar_dialect::commands::INTERVAL_DEFAULT {
            self.params.set(index, def.default).is_ok()
        } else if interval_us < 0.0 {
            // "Off": the status and the series can stop; DISTANCE_SENSOR cannot (PSN_RATE_HZ >= 10).
            match index {
                idx::STATUS_RATE_HZ => self.params.set(index, 0.0).is_ok(),
                idx::DS_RATE_HZ => self.params.set(idx::DS_ENABLE, 0.0).is_ok(),
                _ => false,
            }
        } else {
            let ok = self.params.set(index, 1e6 / interval_us).is_ok();
            if ok && index == idx::DS_RATE_HZ {
                let _ = self.params.set(idx::DS_ENABLE, 1.0);
            }
            ok
        };
        if ok && index == idx::RATE_HZ && !self.rebuild_estimator() {
            self.params = old.clone();
            return MavResult::MAV_RESULT_DENIED;
        }
        if self.params != old {
            self.mark_dirty();
        }
        if ok {
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            MavResult::MAV_RESULT_DENIED
        }
    }

    fn request_message(&mut self, msg_id: u32) -> MavResult {
        use propsonar_dialect::propsonar::{
            AUTOPILOT_VERSION_DATA, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA, PROPSONAR_STATUS_DATA,
        };
        match msg_id {
            HEARTBEAT_DATA::ID => {
                let hb = telemetry::heartbeat(self.mav_state());
                self.send(&hb);
            }
            DISTANCE_SENSOR_DATA::ID => {
                let Some(est) = self.last else { return MavResult::MAV_RESULT_DENIED };
                let msg = telemetry::distance_sensor(&self.params, &est, self.now);
                self.send(&msg);
            }
            PROPSONAR_STATUS_DATA::ID => self.send_status(self.now),
            AUTOPILOT_VERSION_DATA::ID => self.send(&telemetry::autopilot_version(VERSION)),
            _ => return MavResult::MAV_RESULT_DENIED,
        }
        MavResult::MAV_RESULT_ACCEPTED
    }
}

/// Whether the estimator accepts these parameters (checked without building one).
fn estimator_fits(params: &Params, sample_rate_hz: f32) -> bool {
    let config = params.estimator_config(sample_rate_hz);
    config.frame_len <= MAX_FRAME
        && config.validate().is_ok()
        && params.geometry().validate().is_ok()
}

/// Builds the estimator for `params` into `slot`. Not inlined: the one temporary the dsp
/// constructor returns lives in this frame only, so callers' frames stay small.
#[inline(never)]
fn build_into<'s>(
    slot: &'s mut MaybeUninit<FirmwareEstimator>,
    params: &Params,
    sample_rate_hz: f32,
) -> &'s mut FirmwareEstimator {
    match FirmwareEstimator::new(params.estimator_config(sample_rate_hz), &params.geometry()) {
        Ok(e) => slot.write(e),
        Err(_) => {
            let d = Params::default();
            match FirmwareEstimator::new(d.estimator_config(sample_rate_hz), &d.geometry()) {
                Ok(e) => slot.write(e),
                // The defaults are valid at every sample rate dsp supports (tested); a board
                // passing an unsupported rate is a programming error.
                Err(_) => panic!("default estimator config rejected for this sample rate"),
            }
        }
    }
}

/// Replaces `estimator` with one for `config`; false (unchanged) if refused. Not inlined, for the
/// same reason as [`build_into`].
#[inline(never)]
fn replace(
    estimator: &mut FirmwareEstimator,
    config: propsonar_dsp::EstimatorConfig,
    geometry: &propsonar_dsp::Geometry,
) -> bool {
    match FirmwareEstimator::new(config, geometry) {
        Ok(e) => {
            *estimator = e;
            true
        }
        Err(_) => false,
    }
}
