//! The streaming renderer: emitters -> (filtered) histories -> every image path through a
//! windowed-sinc fractional delay at retarded-time geometry -> microphones, plus self-noise.
//!
//! Output sample n depends only on the scene, the seed and d(t) at sample times, never on how the
//! samples were split into blocks.

use std::collections::HashMap;

use crate::error::SimError;
use crate::fractional_delay::{dot, KernelTable, HALF, TAPS};
use crate::motion::Motion;
use crate::noise::{ColoredNoise, PinkNoise, WhiteNoise};
use crate::paths::{main_wall, path_geometry, reflection_sequences, PathGeometry, Reflector};
use crate::recording::LoopBuffer;
use crate::reflection::ShelfFilter;
use crate::scene::{NoiseColor, Reflection, Scene};
use crate::signal::{SignalGen, SignalModel};

/// Random-stream numbers: emitter i uses `STREAM_EMITTERS + i`, mic m's self-noise `STREAM_SELF + m`.
const STREAM_EMITTERS: u64 = 1 << 20;
const STREAM_SELF: u64 = 2 << 20;
/// Fixed-point iterations for the retarded emission time (|v| / c < 0.01: two reach 1e-4 of a mm).
const RETARDED_ITERATIONS: usize = 2;
/// Spacing (output samples) of the exact geometry evaluations; delays are linear in between
/// (16 samples = 0.36 ms at 44.1 kHz: the delay's curvature over that is far below 1e-6 samples).
const GEOMETRY_GRID: i64 = 16;
/// Histories are trimmed once this many samples are no longer needed.
const TRIM_BATCH: usize = 8192;
/// Block length used by [`Simulator::render`].
const RENDER_CHUNK: usize = 4096;

/// Samples of one signal indexed by absolute sample index, trimmed from the front as time goes on.
#[derive(Debug, Clone)]
struct History<T> {
    first: i64,
    buf: Vec<T>,
}

impl<T: Copy> History<T> {
    fn new(first: i64) -> Self {
        Self { first, buf: Vec::new() }
    }
    fn end(&self) -> i64 {
        self.first + self.buf.len() as i64
    }
    /// Drops samples before `index`, in batches (so tiny blocks don't move the buffer every time).
    fn trim_before(&mut self, index: i64) {
        let n = (index - self.first).clamp(0, self.buf.len() as i64) as usize;
        if n >= TRIM_BATCH {
            self.buf.drain(..n);
            self.first += n as i64;
        }
    }
}

#[derive(Debug, Clone)]
struct Chain {
    filters: Vec<ShelfFilter>,
    history: History<f32>,
}

#[derive(Debug, Clone)]
struct Envelope {
    pole: f64,
    reference_speed_m_s: f64,
    smoothed_speed_m_s: f64,
}

#[derive(Debug, Clone)]
struct Emitter {
    signal: SignalGen,
    envelope: Option<Envelope>,
    chains: Vec<Chain>,
}

/// (position, mounted on the vehicle, signal, amplitude, speed envelope) of an emitter being built.
type EmitterSpec<'a> = ([f64; 3], bool, &'a SignalModel, f64, Option<Envelope>);

#[derive(Debug, Clone, Copy)]
struct Path {
    emitter: usize,
    chain: usize,
    mic: usize,
    geometry: PathGeometry,
    /// Reflection and mic gain (linear) times the emitter's amplitude.
    gain: f64,
}

/// Renders a [`Scene`] block by block. See the crate docs.
#[derive(Debug, Clone)]
pub struct Simulator {
    sample_rate_hz: f64,
    samples_per_metre: f64,
    table: &'static KernelTable,
    emitters: Vec<Emitter>,
    paths: Vec<Path>,
    mic_offsets_samples: Vec<f64>,
    self_noise: Vec<(ColoredNoise, f64)>,
    /// Next output sample index.
    next_output: i64,
    /// Next emitter sample index to generate.
    next_emission: i64,
    /// How far ahead of the output emitters are generated (samples).
    lookahead: i64,
    /// Longest delay any path can have (samples), sizing the histories.
    max_delay_samples: i64,
    /// Wall distance at each output sample (for retarded-time geometry and actuator speed).
    distance: History<f64>,
    distance_range_m: (f64, f64),
    last_distance_m: Option<f64>,
    scratch_distance: Vec<f64>,
}

fn validate(scene: &Scene) -> Result<(), SimError> {
    let bad = |s: String| Err(SimError::InvalidScene(s));
    if !(scene.sample_rate_hz.is_finite() && (1000.0..=400_000.0).contains(&scene.sample_rate_hz)) {
        return bad(format!("sample_rate_hz {} outside 1000..400000", scene.sample_rate_hz));
    }
    if !(scene.sound_speed_m_s.is_finite() && scene.sound_speed_m_s > 10.0) {
        return bad(format!("sound_speed_m_s {}", scene.sound_speed_m_s));
    }
    if scene.mics.is_empty() {
        return bad("no microphones".into());
    }
    if scene.image_order > 2 {
        return bad(format!("image_order {} (1 or 2 supported)", scene.image_order));
    }
    let (lo, hi) = scene.wall_distance_range_m;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo && hi <= 1000.0) {
        return bad(format!("wall_distance_range_m ({lo}, {hi})"));
    }
    let front = scene.geometry().front_extent_m();
    if lo <= front {
        return bad(format!(
            "wall_distance_range_m starts at {lo} m, inside the vehicle (front at {front} m)"
        ));
    }
    for m in &scene.mics {
        if !(m.timing_offset_s.abs() < 0.01 && m.gain_db.abs() < 60.0) {
            return bad("mic timing offset must be < 10 ms and gain error < 60 dB".into());
        }
    }
    let refl_ok = |r: &Reflection| match *r {
        Reflection::Constant(g) => g.is_finite() && g.abs() <= 1.0,
        Reflection::Shelf { low, high, corner_hz } => {
            low.abs() <= 1.0 && high.abs() <= 1.0 && corner_hz > 0.0 && corner_hz.is_finite()
        }
    };
    if scene.wall.as_ref().is_some_and(|r| !refl_ok(r))
        || scene.planes.iter().any(|p| !refl_ok(&p.reflection))
    {
        return bad("reflection coefficients must be within [-1, 1], corner_hz > 0".into());
    }
    Ok(())
}

fn load_recordings(
    scene: &Scene,
) -> Result<HashMap<(std::path::PathBuf, usize), LoopBuffer>, SimError> {
    let mut cache = HashMap::new();
    let models = scene
        .sources
        .iter()
        .map(|s| &s.signal)
        .chain(scene.ambient.iter().map(|a| &a.signal))
        .chain(scene.actuator.iter().map(|a| &a.signal));
    for model in models {
        if let SignalModel::Recording { path, channel, .. } = model {
            if let std::collections::hash_map::Entry::Vacant(slot) =
                cache.entry((path.clone(), *channel))
            {
                slot.insert(LoopBuffer::load(path, *channel, scene.sample_rate_hz)?);
            }
        }
    }
    Ok(cache)
}

fn db_to_amplitude(db: f64) -> f64 {
    10f64.powf(db / 20.0)
}

impl Simulator {
    /// Prepares the scene (loads and resamples recordings, builds every image path) with `seed`.
    pub fn new(scene: Scene, seed: u64) -> Result<Self, SimError> {
        validate(&scene)?;
        let fs = scene.sample_rate_hz;
        let c = scene.sound_speed_m_s;
        let recordings = load_recordings(&scene)?;
        let recording_for = |m: &SignalModel| match m {
            SignalModel::Recording { path, channel, .. } => {
                recordings.get(&(path.clone(), *channel)).cloned()
            }
            _ => None,
        };

        let mut reflectors: Vec<Reflector> = Vec::new();
        if let Some(r) = scene.wall {
            reflectors.push(main_wall(r));
        }
        reflectors.extend(scene.planes.iter().map(Reflector::from));
        let sequences = reflection_sequences(&reflectors, scene.image_order);
        let mic_gain: Vec<f64> = scene.mics.iter().map(|m| db_to_amplitude(m.gain_db)).collect();

        let table = KernelTable::shared();
        let white_gain = table.white_power_gain();
        // Level normalisation: the propellers' direct power at mic 0.
        let direct_power = |mic: usize, scale: f64| -> f64 {
            scene
                .sources
                .iter()
                .map(|s| {
                    let g = path_geometry(
                        s.position_m,
                        true,
                        scene.mics[mic].position_m,
                        &[],
                        &reflectors,
                    );
                    let r = g.length_m(0.0, 0.0).max(1e-3);
                    // White sources lose the top of the band in the interpolator; the others have
                    // next to no power there.
                    let band = if s.signal == SignalModel::White { white_gain } else { 1.0 };
                    band * (scale * s.level * mic_gain[mic] / r).powi(2)
                })
                .sum()
        };
        let p0_unscaled = direct_power(0, 1.0);
        let scale = match scene.output_rms {
            Some(target) if p0_unscaled > 0.0 => target / p0_unscaled.sqrt(),
            _ => 1.0,
        };
        let p0 = direct_power(0, scale);
        let p0_rms = p0.sqrt();

        // Emitters: (position, mounted, model, amplitude, envelope).
        let mut specs: Vec<EmitterSpec<'_>> = Vec::new();
        for s in &scene.sources {
            specs.push((s.position_m, true, &s.signal, s.level * scale, None));
        }
        let d_ref = scene.reference_wall_distance_m;
        for a in &scene.ambient {
            let dx = a.position_m[0] + d_ref;
            let r = (dx * dx + a.position_m[1].powi(2) + a.position_m[2].powi(2)).sqrt().max(1e-3);
            specs.push((
                a.position_m,
                false,
                &a.signal,
                p0_rms * db_to_amplitude(a.level_db) * r,
                None,
            ));
        }
        if let Some(act) = &scene.actuator {
            let r = act.position_m.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-3);
            let env = Envelope {
                pole: (-1.0 / (act.smoothing_s.max(1e-4) * fs)).exp(),
                reference_speed_m_s: act.reference_speed_m_s.max(1e-6),
                smoothed_speed_m_s: 0.0,
            };
            specs.push((
                act.position_m,
                true,
                &act.signal,
                p0_rms * db_to_amplitude(act.level_db) * r,
                Some(env),
            ));
        }

        let (d_lo, d_hi) = scene.wall_distance_range_m;
        let mut emitters = Vec::new();
        let mut paths = Vec::new();
        let mut max_len_m: f64 = 0.0;
        for (e, (position, mounted, model, amplitude, envelope)) in specs.into_iter().enumerate() {
            let signal =
                SignalGen::new(model, fs, seed, STREAM_EMITTERS + e as u64, recording_for(model));
            let mut chains: Vec<(Vec<usize>, Chain)> = Vec::new();
            for seq in &sequences {
                // Constant reflections multiply the gain; shelves need their own filtered copy.
                let mut gain = amplitude;
                let mut shelves: Vec<usize> = Vec::new();
                for &i in seq {
                    match reflectors[i].reflection {
                        Reflection::Constant(g) => gain *= g,
                        Reflection::Shelf { .. } => shelves.push(i),
                    }
                }
                shelves.sort_unstable();
                let chain = match chains.iter().position(|(k, _)| *k == shelves) {
                    Some(i) => i,
                    None => {
                        let filters = shelves
                            .iter()
                            .filter_map(|&i| match reflectors[i].reflection {
                                Reflection::Shelf { low, high, corner_hz } => {
                                    Some(ShelfFilter::new(low, high, corner_hz, fs))
                                }
                                Reflection::Constant(_) => None,
                            })
                            .collect();
                        chains.push((shelves, Chain { filters, history: History::new(0) }));
                        chains.len() - 1
                    }
                };
                for (m, mic) in scene.mics.iter().enumerate() {
                    let geometry =
                        path_geometry(position, mounted, mic.position_m, seq, &reflectors);
                    let worst = |d: f64| {
                        (geometry.a.abs() + geometry.be.abs() * d + d).hypot(geometry.c.sqrt())
                    };
                    max_len_m = max_len_m.max(worst(d_hi)).max(worst(d_lo));
                    paths.push(Path {
                        emitter: e,
                        chain,
                        mic: m,
                        geometry,
                        gain: gain * mic_gain[m],
                    });
                }
            }
            emitters.push(Emitter {
                signal,
                envelope,
                chains: chains.into_iter().map(|(_, c)| c).collect(),
            });
        }

        let mic_offsets_samples: Vec<f64> =
            scene.mics.iter().map(|m| m.timing_offset_s * fs).collect();
        let max_advance = mic_offsets_samples.iter().fold(0.0f64, |a, &o| a.max(-o)).ceil() as i64;
        let max_lag = mic_offsets_samples.iter().fold(0.0f64, |a, &o| a.max(o)).ceil() as i64;
        let lookahead = HALF as i64 + 2 + max_advance;
        let max_delay_samples = (max_len_m / c * fs).ceil() as i64 + max_lag + TAPS as i64 + 4;

        let self_noise = match scene.self_noise {
            None => Vec::new(),
            Some(sn) => (0..scene.mics.len())
                .map(|m| {
                    let stream = STREAM_SELF + m as u64;
                    let gen = match sn.color {
                        NoiseColor::White => ColoredNoise::White(WhiteNoise::new(seed, stream)),
                        NoiseColor::Pink => ColoredNoise::Pink(PinkNoise::new(seed, stream)),
                    };
                    (gen, direct_power(m, scale).sqrt() * db_to_amplitude(-sn.snr_db))
                })
                .collect(),
        };

        let mut sim = Self {
            sample_rate_hz: fs,
            samples_per_metre: fs / c,
            table,
            emitters,
            paths,
            mic_offsets_samples,
            self_noise,
            next_output: 0,
            next_emission: -max_delay_samples,
            lookahead,
            max_delay_samples,
            distance: History::new(0),
            distance_range_m: (d_lo, d_hi),
            last_distance_m: None,
            scratch_distance: Vec::new(),
        };
        for e in &mut sim.emitters {
            for ch in &mut e.chains {
                ch.history = History::new(sim.next_emission);
            }
        }
        // Warm start: the sources have been running before t = 0.
        sim.generate_until(sim.lookahead);
        Ok(sim)
    }

    /// Sample rate in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Number of output channels (microphones).
    pub fn channels(&self) -> usize {
        self.mic_offsets_samples.len()
    }

    /// Time of the next output sample (s).
    pub fn time_s(&self) -> f64 {
        self.next_output as f64 / self.sample_rate_hz
    }

    /// Wall distance at the last rendered sample (after clamping), if any.
    pub fn last_wall_distance_m(&self) -> Option<f64> {
        self.last_distance_m
    }

    /// Number of propagation paths (emitters x image sources x mics).
    pub fn path_count(&self) -> usize {
        self.paths.len()
    }

    /// Renders the next `out[0].len()` samples into `out` (one slice per mic, overwritten), with the
    /// wall at `wall_distance_m(t)` metres at output time t seconds (clamped to the scene's range).
    pub fn render_block<S: AsMut<[f32]>>(
        &mut self,
        out: &mut [S],
        wall_distance_m: impl Fn(f64) -> f64,
    ) -> Result<(), SimError> {
        let n_mics = self.channels();
        if out.len() != n_mics {
            return Err(SimError::OutputShape {
                expected: n_mics,
                got: format!("{} channels", out.len()),
            });
        }
        let n = out[0].as_mut().len();
        if out.iter_mut().any(|o| o.as_mut().len() != n) {
            return Err(SimError::OutputShape {
                expected: n_mics,
                got: "channels of different lengths".into(),
            });
        }
        if n == 0 {
            return Ok(());
        }
        let n0 = self.next_output;
        let (lo, hi) = self.distance_range_m;
        let mut ds = std::mem::take(&mut self.scratch_distance);
        ds.clear();
        for i in 0..n {
            let d = wall_distance_m((n0 + i as i64) as f64 / self.sample_rate_hz);
            ds.push(if d.is_finite() { d.clamp(lo, hi) } else { lo });
        }
        if self.distance.buf.is_empty() {
            self.distance = History::new(n0);
        }
        self.distance.buf.extend_from_slice(&ds);
        self.last_distance_m = ds.last().copied();

        self.generate_until(n0 + n as i64 + self.lookahead);

        for o in out.iter_mut() {
            o.as_mut().fill(0.0);
        }
        // Path delays are evaluated exactly on a fixed grid of output indices (multiples of
        // GEOMETRY_GRID, independent of block boundaries) and interpolated linearly in between.
        let grid_after =
            (n0 + n as i64 + GEOMETRY_GRID - 1).div_euclid(GEOMETRY_GRID) * GEOMETRY_GRID;
        let future = {
            let d = wall_distance_m(grid_after as f64 / self.sample_rate_hz);
            if d.is_finite() {
                d.clamp(lo, hi)
            } else {
                lo
            }
        };
        let d_recv = |idx: i64| -> f64 {
            let h = &self.distance;
            if idx >= h.end() {
                future
            } else {
                h.buf[(idx - h.first).max(0) as usize]
            }
        };
        for path in &self.paths {
            let history = &self.emitters[path.emitter].chains[path.chain].history;
            let o = out[path.mic].as_mut();
            let delay_at = |idx: i64| self.path_delay(path, idx, d_recv(idx));
            let mut g0 = n0.div_euclid(GEOMETRY_GRID) * GEOMETRY_GRID;
            let (mut delay0, mut r0) = delay_at(g0);
            while g0 < n0 + n as i64 {
                let g1 = g0 + GEOMETRY_GRID;
                let (delay1, r1) = delay_at(g1);
                let (dd, dr) =
                    ((delay1 - delay0) / GEOMETRY_GRID as f64, (r1 - r0) / GEOMETRY_GRID as f64);
                for idx in g0.max(n0)..g1.min(n0 + n as i64) {
                    let f = (idx - g0) as f64;
                    let pos = idx as f64 - (delay0 + dd * f);
                    let r = r0 + dr * f;
                    let (first, kernel) = self.table.locate(pos);
                    let start = (first - history.first) as usize;
                    o[(idx - n0) as usize] += (path.gain / r.max(1e-3)) as f32
                        * dot(kernel, &history.buf[start..start + TAPS]);
                }
                (g0, delay0, r0) = (g1, delay1, r1);
            }
        }
        for (o, (gen, scale)) in out.iter_mut().zip(self.self_noise.iter_mut()) {
            for y in o.as_mut() {
                *y += (*scale * gen.next_sample()) as f32;
            }
        }

        self.next_output = n0 + n as i64;
        let keep_from = self.next_output - self.max_delay_samples;
        for e in &mut self.emitters {
            for ch in &mut e.chains {
                ch.history.trim_before(keep_from);
            }
        }
        self.distance.trim_before(keep_from - 2);
        self.scratch_distance = ds;
        Ok(())
    }

    /// Renders the next block with the wall distance moving linearly from the last rendered value to
    /// `wall_distance_end_m` at the block's last sample (for simulators that only know the vehicle's
    /// position at block ends, like the SITL loop).
    pub fn render_block_to<S: AsMut<[f32]>>(
        &mut self,
        out: &mut [S],
        wall_distance_end_m: f64,
    ) -> Result<(), SimError> {
        let n = out.first_mut().map_or(0, |o| o.as_mut().len());
        let start = self.last_distance_m.unwrap_or(wall_distance_end_m);
        let t0 = self.time_s() - 1.0 / self.sample_rate_hz;
        let span = n as f64 / self.sample_rate_hz;
        self.render_block(out, |t| {
            start + (wall_distance_end_m - start) * ((t - t0) / span).clamp(0.0, 1.0)
        })
    }

    /// Renders `duration_s` seconds following `motion`, returning one vector per mic.
    pub fn render(&mut self, motion: &Motion, duration_s: f64) -> Result<Vec<Vec<f32>>, SimError> {
        let total = (duration_s.max(0.0) * self.sample_rate_hz).round() as usize;
        let mut out = vec![vec![0f32; total]; self.channels()];
        let mut block = vec![vec![0f32; RENDER_CHUNK]; self.channels()];
        let mut done = 0;
        while done < total {
            let n = RENDER_CHUNK.min(total - done);
            for b in &mut block {
                b.resize(n, 0.0);
            }
            self.render_block(&mut block, |t| motion.distance_m(t))?;
            for (o, b) in out.iter_mut().zip(&block) {
                o[done..done + n].copy_from_slice(b);
            }
            done += n;
        }
        Ok(out)
    }

    /// Exact delay (samples, mic timing error included) and length (m) of `path` for output index
    /// `idx` with the wall at `d_r` at reception, solving the retarded emission time.
    #[inline]
    fn path_delay(&self, path: &Path, idx: i64, d_r: f64) -> (f64, f64) {
        let g = path.geometry;
        let spm = self.samples_per_metre;
        let mut r = g.length_m(d_r, d_r);
        if g.be != 0.0 {
            for _ in 0..RETARDED_ITERATIONS {
                let d_e = distance_at(&self.distance, idx as f64 - r * spm);
                r = g.length_m(d_e, d_r);
            }
        }
        (r * spm + self.mic_offsets_samples[path.mic], r)
    }

    fn generate_until(&mut self, end: i64) {
        let fs = self.sample_rate_hz;
        let lookahead = self.lookahead;
        for k in self.next_emission..end {
            for e in &mut self.emitters {
                let mut x = e.signal.next_sample(k);
                if let Some(env) = &mut e.envelope {
                    // Speed at output time k - lookahead (only past wall distances are known).
                    let j = k - lookahead;
                    let speed = if j >= 1 && j < self.distance.end() && j > self.distance.first {
                        let h = &self.distance;
                        ((h.buf[(j - h.first) as usize] - h.buf[(j - 1 - h.first) as usize]) * fs)
                            .abs()
                    } else {
                        0.0
                    };
                    env.smoothed_speed_m_s =
                        env.pole * env.smoothed_speed_m_s + (1.0 - env.pole) * speed;
                    x *= env.smoothed_speed_m_s / env.reference_speed_m_s;
                }
                for ch in &mut e.chains {
                    let y = ch.filters.iter_mut().fold(x, |acc, f| f.process(acc));
                    ch.history.buf.push(y as f32);
                }
            }
        }
        self.next_emission = self.next_emission.max(end);
    }
}

/// Wall distance at fractional output index `index` (linear interpolation; held outside the history).
#[inline]
fn distance_at(h: &History<f64>, index: f64) -> f64 {
    let rel = index - h.first as f64;
    if rel <= 0.0 {
        return h.buf[0];
    }
    let i = rel.floor() as usize;
    if i + 1 >= h.buf.len() {
        return h.buf[h.buf.len() - 1];
    }
    let f = rel - i as f64;
    h.buf[i] * (1.0 - f) + h.buf[i + 1] * f
}
