//! A straightforward f64 reference of both pipelines, written from the definitions (naive DFT,
//! CSD matrices, beam weights solved from "unit gain towards the look direction, null towards the
//! other" by Cramer's rule), to check the estimator's f32 fast path against.

use std::collections::VecDeque;

use super::naive::{dft_real, idft_hermitian};
use propsonar_dsp::{
    Averaging, EstimatorConfig, Geometry, Method, SpectralWindow, Steering, Weighting,
};
use rustfft::num_complex::Complex64;

type Csd = [[Complex64; 2]; 2];

pub struct ReferencePipeline {
    config: EstimatorConfig,
    geometry: Geometry,
    history: VecDeque<Vec<Csd>>,
    ema: Vec<Csd>,
    frames: usize,
}

fn unit(d: [f32; 3]) -> [f64; 3] {
    let v = [f64::from(d[0]), f64::from(d[1]), f64::from(d[2])];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

impl ReferencePipeline {
    pub fn new(config: EstimatorConfig, geometry: Geometry) -> Self {
        Self { config, geometry, history: VecDeque::new(), ema: Vec::new(), frames: 0 }
    }

    fn band(&self) -> (usize, usize) {
        let n = self.config.frame_len as f64;
        let fs = f64::from(self.config.sample_rate_hz);
        let (lo, hi) = self.config.effective_band_hz();
        let k_lo = ((f64::from(lo) * n / fs).ceil() as usize).max(1);
        let k_hi = ((f64::from(hi) * n / fs).floor() as usize).min(self.config.frame_len / 2 - 1);
        (k_lo, k_hi)
    }

    fn spectral_window(&self, k: usize) -> f64 {
        let n = self.config.frame_len as f64;
        let fs = f64::from(self.config.sample_rate_hz);
        let (lo, hi) = self.config.effective_band_hz();
        let (lo, hi) = (f64::from(lo), f64::from(hi));
        let f = k as f64 * fs / n;
        if f < lo || f > hi {
            return 0.0;
        }
        let x = (f - lo) / (hi - lo);
        match self.config.spectral_window {
            SpectralWindow::Rectangular => 1.0,
            SpectralWindow::Hann => (std::f64::consts::PI * x).sin().powi(2),
            SpectralWindow::Tukey => {
                // raised-cosine tapers over the outer 1/8 of the band at each end, flat between
                let edge = 0.125;
                let t = (x.min(1.0 - x) / edge).min(1.0);
                0.5 * (1.0 - (std::f64::consts::PI * t).cos())
            }
        }
    }

    /// Feeds one frame, returns the delay series (lags 0..n/2).
    pub fn process(&mut self, front: &[f32], rear: &[f32]) -> Vec<f64> {
        let n = self.config.frame_len;
        let hann = |t: usize| 0.5 - 0.5 * (std::f64::consts::TAU * t as f64 / n as f64).cos();
        let spectrum = |x: &[f32]| {
            dft_real(
                &x.iter().enumerate().map(|(t, &v)| f64::from(v) * hann(t)).collect::<Vec<_>>(),
            )
        };
        let (x1, x2) = (spectrum(front), spectrum(rear));
        let (k_lo, k_hi) = self.band();
        let csd: Vec<Csd> = (k_lo..=k_hi)
            .map(|k| {
                let x = [x1[k], x2[k]];
                [[x[0] * x[0].conj(), x[0] * x[1].conj()], [x[1] * x[0].conj(), x[1] * x[1].conj()]]
            })
            .collect();
        let kk = self.config.csd_frames;
        let averaged: Vec<Csd> = match self.config.averaging {
            Averaging::Boxcar => {
                self.history.push_back(csd);
                if self.history.len() > kk {
                    self.history.pop_front();
                }
                (0..=k_hi - k_lo)
                    .map(|i| {
                        let mut s = [[Complex64::default(); 2]; 2];
                        for frame in &self.history {
                            for a in 0..2 {
                                for b in 0..2 {
                                    s[a][b] += frame[i][a][b] / self.history.len() as f64;
                                }
                            }
                        }
                        s
                    })
                    .collect()
            }
            Averaging::Exponential => {
                let alpha = (2.0 / (kk as f64 + 1.0)).max(1.0 / (self.frames as f64 + 1.0));
                if self.ema.is_empty() {
                    self.ema = vec![[[Complex64::default(); 2]; 2]; csd.len()];
                }
                for (e, c) in self.ema.iter_mut().zip(&csd) {
                    for a in 0..2 {
                        for b in 0..2 {
                            e[a][b] += alpha * (c[a][b] - e[a][b]);
                        }
                    }
                }
                self.ema.clone()
            }
        };
        self.frames += 1;

        let mut w = vec![Complex64::default(); n / 2 + 1];
        for (i, r) in averaged.iter().enumerate() {
            let k = k_lo + i;
            let value = match self.config.method {
                Method::Beam => self.beam_bin(k, r),
                Method::Channel => {
                    let (p1, p2) = (r[0][0].re, r[1][1].re);
                    let m = 0.5 * (p1.sqrt() + p2.sqrt());
                    Complex64::new((p1 - p2) / (m * m), 0.0)
                }
            };
            w[k] = value * self.spectral_window(k);
        }
        idft_hermitian(&w, n, 0..n / 2)
    }

    fn beam_bin(&self, k: usize, r: &Csd) -> Complex64 {
        let n = self.config.frame_len as f64;
        let fs = f64::from(self.config.sample_rate_hz);
        let omega = std::f64::consts::TAU * k as f64 * fs / n;
        let c = f64::from(self.geometry.sound_speed_m_s);
        let centre = self.geometry.array_centre();
        let steer = |dir: [f64; 3]| -> [Complex64; 2] {
            let mut a = [Complex64::default(); 2];
            for (m, p) in self.geometry.mics.iter().enumerate() {
                let rel: Vec<f64> = (0..3).map(|i| f64::from(p[i] - centre[i])).collect();
                let tau = (rel[0] * dir[0] + rel[1] * dir[1] + rel[2] * dir[2]) / c;
                a[m] = Complex64::from_polar(1.0, omega * tau);
            }
            a
        };
        let au = steer(unit(self.config.wall_direction));
        let av = steer(unit(self.config.propeller_direction));
        let eps = 0.5 / 10f64.powf(f64::from(self.config.max_compensation_gain_db) / 20.0);
        // weights h with y = h . X
        let (h, q) = match self.config.steering {
            Steering::DelayAndSum => {
                ([au[0].conj() * 0.5, au[1].conj() * 0.5], [av[0].conj() * 0.5, av[1].conj() * 0.5])
            }
            Steering::Differential => {
                // h . a(null) = 0, h . a(look) = 1, solved by Cramer's rule, then regularised
                // by |det|^2 / (|det|^2 + eps^2).
                let solve = |null: [Complex64; 2], look: [Complex64; 2]| {
                    let det = null[0] * look[1] - null[1] * look[0];
                    let reg = det.norm_sqr() / (det.norm_sqr() + eps * eps);
                    [-null[1] / det * reg, null[0] / det * reg]
                };
                (solve(av, au), solve(au, av))
            }
        };
        let quad = |a: [Complex64; 2], b: [Complex64; 2]| {
            let mut s = Complex64::default();
            for i in 0..2 {
                for j in 0..2 {
                    s += a[i] * b[j].conj() * r[i][j];
                }
            }
            s
        };
        let cross = quad(h, q);
        let den = match self.config.weighting {
            Weighting::Trace => r[0][0].re + r[1][1].re,
            Weighting::Phat => cross.norm(),
            Weighting::Scot => (quad(h, h).re * quad(q, q).re).sqrt(),
        };
        cross / den
    }
}
