//! Test bench: an App on a virtual clock fed DMA-sized blocks of rendered audio, a ground station
//! that encodes requests, and a decoder for everything the app sends.

use std::mem::MaybeUninit;

use propsonar_dialect::params as table;
use propsonar_dialect::propsonar::{
    MavCmd, MavMessage, MavParamType, COMMAND_LONG_DATA, PARAM_SET_DATA,
};
use propsonar_dialect::{Decoder, FrameWriter, MavHeader, MAX_FRAME_LEN};
use propsonar_dsp::Geometry;
use propsonar_firmware::{App, BoardInfo, Port, TEENSY_SAMPLE_RATE_HZ};
use propsonar_time::{Duration, Instant};

pub const FS: f32 = TEENSY_SAMPLE_RATE_HZ;
/// Stereo frames per DMA half buffer on the board (src/board/audio.rs).
pub const BLOCK_FRAMES: usize = 1024;
/// The ground station's identity (QGroundControl's defaults).
pub const GCS: (u8, u8) = (255, 190);
/// The sensor's default identity.
pub const SENSOR: (u8, u8) = (1, 158);

/// Deterministic noise (xorshift64*), seeded per test.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn gaussian(&mut self) -> f64 {
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }
    pub fn byte(&mut self) -> u8 {
        (self.next_u64() >> 56) as u8
    }
}

/// Audio of the paper vehicle's propellers (independent white noise each) reaching the two mics
/// directly and, if `wall_m` is set, off a wall at that distance (image sources, 1/r, fractional
/// delays by windowed-sinc interpolation). Pre-rendered, then handed out block by block.
pub struct Scene {
    front: Vec<f32>,
    rear: Vec<f32>,
    pos: usize,
}

/// Taps each side of the fractional-delay interpolator.
const SINC_HALF_TAPS: i64 = 24;
/// Wall reflection coefficient.
const REFLECTION: f64 = 0.8;

impl Scene {
    pub fn render(seconds: f64, wall_m: Option<f64>, amplitude: f64, seed: u64) -> Scene {
        let g = Geometry::paper_vehicle();
        let c = f64::from(g.sound_speed_m_s);
        let fs = f64::from(FS);
        let n = (seconds * fs) as usize;
        let margin = 2048usize;
        let mut rng = Rng::new(seed);
        let sources: Vec<Vec<f64>> = g
            .propellers
            .iter()
            .map(|_| (0..n + 2 * margin).map(|_| rng.gaussian()).collect())
            .collect();
        let mut mics = [vec![0.0f64; n], vec![0.0f64; n]];
        for (k, p) in g.propellers.iter().enumerate() {
            let p = p.map(f64::from);
            let mut paths = vec![(p, 1.0)];
            if let Some(d) = wall_m {
                paths.push(([2.0 * d - p[0], p[1], p[2]], REFLECTION));
            }
            for (m, mic) in g.mics.iter().enumerate() {
                let mic = mic.map(f64::from);
                for &(src, gain) in &paths {
                    let r = ((mic[0] - src[0]).powi(2)
                        + (mic[1] - src[1]).powi(2)
                        + (mic[2] - src[2]).powi(2))
                    .sqrt();
                    let delay = r / c * fs;
                    let amp = gain / r;
                    add_delayed(&mut mics[m], &sources[k], margin, delay, amp * amplitude);
                }
            }
        }
        let [front, rear] = mics;
        Scene {
            front: front.iter().map(|&v| v as f32).collect(),
            rear: rear.iter().map(|&v| v as f32).collect(),
            pos: 0,
        }
    }

    /// Silence (a disconnected data line reads zeros).
    pub fn silence(seconds: f64) -> Scene {
        let n = (seconds * f64::from(FS)) as usize;
        Scene { front: vec![0.0; n], rear: vec![0.0; n], pos: 0 }
    }

    /// Next block as interleaved 32-bit I2S slots (24-bit samples left-justified, clipped to
    /// full scale as a mic's ADC would), or None at the end.
    pub fn next_block(&mut self) -> Option<Vec<u32>> {
        if self.pos + BLOCK_FRAMES > self.front.len() {
            return None;
        }
        let range = self.pos..self.pos + BLOCK_FRAMES;
        self.pos += BLOCK_FRAMES;
        Some(
            self.front[range.clone()]
                .iter()
                .zip(&self.rear[range])
                .flat_map(|(&f, &r)| [slot(f), slot(r)])
                .collect(),
        )
    }
}

/// A sample as an I2S slot: 24-bit two's complement, left-justified in 32 bits.
pub fn slot(x: f32) -> u32 {
    let s24 = (f64::from(x) * 8_388_608.0).round().clamp(-8_388_608.0, 8_388_607.0) as i32;
    (s24 << 8) as u32
}

fn add_delayed(out: &mut [f64], src: &[f64], margin: usize, delay: f64, amp: f64) {
    let whole = delay.floor() as i64;
    let frac = delay - delay.floor();
    let taps: Vec<f64> = (-SINC_HALF_TAPS + 1..=SINC_HALF_TAPS)
        .map(|j| {
            let x = j as f64 - frac;
            let sinc = if x.abs() < 1e-12 {
                1.0
            } else {
                (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
            };
            let w = 0.5 + 0.5 * (std::f64::consts::PI * x / SINC_HALF_TAPS as f64).cos();
            sinc * w
        })
        .collect();
    for (t, o) in out.iter_mut().enumerate() {
        // out[t] = src(t - delay): src index = t + margin - whole - j ... around the fraction.
        let base = t as i64 + margin as i64 - whole;
        let mut acc = 0.0;
        for (i, j) in (-SINC_HALF_TAPS + 1..=SINC_HALF_TAPS).enumerate() {
            let idx = base - j;
            if idx >= 0 && (idx as usize) < src.len() {
                acc += src[idx as usize] * taps[i];
            }
        }
        *o += amp * acc;
    }
}

/// How often [`Bench::idle`] polls.
const IDLE_POLL_PERIOD: Duration = Duration::from_millis(10);

/// The time one DMA block of audio takes (BLOCK_FRAMES at FS).
pub fn block_duration() -> Duration {
    propsonar_time::duration_from_secs_f64(BLOCK_FRAMES as f64 / f64::from(FS))
}

/// The app on a virtual clock with a ground station attached to a port.
pub struct Bench {
    pub app: Box<App<'static>>,
    /// The virtual clock (boot at zero, unless a test starts it after a long uptime).
    pub now: Instant,
    gcs: FrameWriter,
    out: [Vec<u8>; 2],
    decoders: [Decoder; 2],
}

impl Bench {
    pub fn new() -> Bench {
        Bench::with_stored(&[])
    }

    /// A fresh bench that has played all of `scene`.
    pub fn after_playing(mut scene: Scene) -> Bench {
        let mut b = Bench::new();
        b.play(&mut scene);
        b
    }

    pub fn with_stored(stored: &[u8]) -> Bench {
        Bench::starting_at(Instant::ZERO, stored)
    }

    /// A bench whose clock starts at `start` (e.g. 50 days after boot, past 2^32 ms).
    pub fn starting_at(start: Instant, stored: &[u8]) -> Bench {
        Bench {
            // Leaked: a test's estimator lives as long as the test process (~115 KiB each).
            app: Box::new(App::new(
                BoardInfo::teensy40(FS),
                stored,
                Box::leak(Box::new(MaybeUninit::uninit())),
            )),
            now: start,
            gcs: FrameWriter::new(GCS.0, GCS.1),
            out: [Vec::new(), Vec::new()],
            decoders: [Decoder::default(), Decoder::default()],
        }
    }

    pub fn now(&self) -> Instant {
        self.now
    }

    /// Feeds the whole scene block by block (with a poll after each, as the main loop does).
    pub fn play(&mut self, scene: &mut Scene) {
        while let Some(block) = scene.next_block() {
            self.now += block_duration();
            let now = self.now();
            self.app.on_audio(now, &block);
            self.tick();
        }
    }

    /// Lets time pass without audio (polling every 10 ms).
    pub fn idle(&mut self, ms: f64) {
        let end = self.now + propsonar_time::duration_from_secs_f64(ms / 1e3);
        while self.now < end {
            self.now += IDLE_POLL_PERIOD;
            self.tick();
        }
    }

    /// A poll at the current time, with what it sent collected.
    pub fn tick(&mut self) {
        self.step(false);
    }

    /// What the board's main loop does at the current time: a poll (if `only_when_due`, only
    /// once [`App::poll_timeout`] has come), then the queues drained into what was sent.
    pub fn step(&mut self, only_when_due: bool) {
        let now = self.now();
        if !only_when_due || self.app.poll_timeout().is_some_and(|t| t <= now) {
            self.app.poll(now);
        }
        for (i, port) in [Port::Telem, Port::Usb].into_iter().enumerate() {
            self.app.tx_queue(port).drain_to(&mut self.out[i]);
        }
    }

    /// Encodes `msg` as the ground station and delivers it on `port`.
    pub fn send(&mut self, port: Port, msg: &MavMessage) {
        let bytes = self.encode(msg);
        self.receive(port, &bytes);
    }

    /// Encodes `msg` as `sender` (system id, component id) and delivers it on `port`.
    pub fn send_from(&mut self, port: Port, sender: (u8, u8), msg: &MavMessage) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let bytes = FrameWriter::new(sender.0, sender.1)
            .write(msg, &mut buf)
            .expect("test messages encode")
            .to_vec();
        self.receive(port, &bytes);
    }

    pub fn encode(&mut self, msg: &MavMessage) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        self.gcs.write(msg, &mut buf).expect("test messages encode").to_vec()
    }

    /// Raw bytes in on `port`, then a poll.
    pub fn receive(&mut self, port: Port, bytes: &[u8]) {
        let now = self.now();
        self.app.on_bytes(now, port, bytes);
        self.tick();
    }

    /// Bytes sent on `port` since the last call.
    pub fn take_bytes(&mut self, port: Port) -> Vec<u8> {
        std::mem::take(&mut self.out[port as usize])
    }

    /// Everything sent on `port` since the last call, decoded with the full dialect; every
    /// byte must belong to a valid frame.
    pub fn take(&mut self, port: Port) -> Vec<(MavHeader, MavMessage)> {
        let bytes = self.take_bytes(port);
        let mut msgs = Vec::new();
        for event in self.decoders[port as usize].feed(&bytes) {
            match event {
                Ok(f) => msgs.push((f.header, f.message)),
                Err(e) => panic!("the app sent an undecodable frame: {e}"),
            }
        }
        assert_eq!(self.decoders[port as usize].stats().skipped_bytes, 0, "bytes outside frames");
        msgs
    }
}

/// PARAM_SET of `name` to `value` for the sensor, declared as `param_type`.
pub fn param_set(name: &str, value: f32, param_type: MavParamType) -> MavMessage {
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        target_system: SENSOR.0,
        target_component: SENSOR.1,
        param_id: table::param_id_bytes(name).into(),
        param_value: value,
        param_type,
    })
}

/// COMMAND_LONG `cmd` for the sensor with `param3` (calibration: 1 = free field); a reboot
/// carries param1 = 1 ("reboot").
pub fn sensor_command(cmd: MavCmd, param3: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: SENSOR.0,
        target_component: SENSOR.1,
        command: cmd,
        param1: if cmd == MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN { 1.0 } else { 0.0 },
        param3,
        ..Default::default()
    })
}

/// Messages of one kind, with their sender.
#[macro_export]
macro_rules! only {
    ($msgs:expr, $variant:ident) => {
        $msgs
            .iter()
            .filter_map(|(h, m)| match m {
                propsonar_dialect::propsonar::MavMessage::$variant(d) => Some((*h, d.clone())),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
}
