//! Distance extraction from a delay series: the paper's rule, and the tracked extractor (peak
//! candidates, side-lobe statistics, gating, re-acquisition, quality and variance). Works on lag
//! bins; band-limited sub-sample refinement is in `refine.rs`.

/// Local maxima considered per frame.
pub(crate) const MAX_CANDIDATES: usize = 4;
/// The paper's rule keeps this many top bins (paper Sec. III-C).
pub(crate) const PAPER_TOP_BINS: usize = 3;
/// Peak-to-side-lobe ratio mapped to quality 0 and 100. The largest of ~500 Gaussian side-lobe
/// samples is about 3 sigma, so 3 means "indistinguishable from noise"; 15 is an unmistakable peak.
const PSR_AT_QUALITY_0: f32 = 3.0;
const PSR_AT_QUALITY_100: f32 = 15.0;
/// A candidate outside the gate must be this much stronger than the best one inside ...
pub(crate) const JUMP_VALUE_RATIO: f32 = 1.5;
/// ... for this many consecutive frames, at a consistent lag, before the tracker jumps to it.
pub(crate) const REACQUIRE_FRAMES: u32 = 3;
/// Frames without an in-gate detection before the track is dropped (about 0.5 s at 2048/44.1k).
pub(crate) const MAX_MISSES: u32 = 10;
/// Smallest gate half-width in units of the peak lobe half-width.
pub(crate) const GATE_MIN_LOBES: f32 = 1.0;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Candidate {
    pub index: usize,
    pub value: f32,
}

/// The `MAX_CANDIDATES` largest strict local maxima of `signal` in `lo..=hi`, strongest first.
/// `signal` must extend one bin beyond both ends (lo >= 1, hi + 1 < len).
pub(crate) fn local_maxima(
    signal: &[f32],
    lo: usize,
    hi: usize,
    out: &mut [Candidate; MAX_CANDIDATES],
) -> usize {
    let mut count = 0;
    for i in lo..=hi {
        let v = signal[i];
        if !(v > signal[i - 1] && v >= signal[i + 1]) {
            continue;
        }
        // insertion into the sorted top list
        let mut pos = count;
        while pos > 0 && out[pos - 1].value < v {
            pos -= 1;
        }
        if pos >= MAX_CANDIDATES {
            continue;
        }
        let end = count.min(MAX_CANDIDATES - 1);
        let mut j = end;
        while j > pos {
            out[j] = out[j - 1];
            j -= 1;
        }
        out[pos] = Candidate { index: i, value: v };
        count = (count + 1).min(MAX_CANDIDATES);
    }
    count
}

/// The paper's top bins: the `PAPER_TOP_BINS` largest samples of `signal[lo..=hi]` (ties: lower
/// lag first), largest first.
pub(crate) fn paper_top_bins(signal: &[f32], lo: usize, hi: usize) -> [Option<usize>; 3] {
    let mut top: [Option<usize>; PAPER_TOP_BINS] = [None; PAPER_TOP_BINS];
    for i in lo..=hi {
        let v = signal[i];
        let mut pos = PAPER_TOP_BINS;
        while pos > 0 && top[pos - 1].is_none_or(|t| signal[t] < v) {
            pos -= 1;
        }
        if pos < PAPER_TOP_BINS {
            let mut j = PAPER_TOP_BINS - 1;
            while j > pos {
                top[j] = top[j - 1];
                j -= 1;
            }
            top[pos] = Some(i);
        }
    }
    top
}

/// Mean and standard deviation of `signal[lo..=hi]` leaving out `exclude` (inclusive range).
pub(crate) fn side_lobe_stats(
    signal: &[f32],
    lo: usize,
    hi: usize,
    exclude: (usize, usize),
) -> (f32, f32) {
    let (mut sum, mut sum2, mut count) = (0.0f64, 0.0f64, 0u32);
    for (i, &v) in signal.iter().enumerate().take(hi + 1).skip(lo) {
        if i >= exclude.0 && i <= exclude.1 {
            continue;
        }
        sum += f64::from(v);
        sum2 += f64::from(v) * f64::from(v);
        count += 1;
    }
    if count < 2 {
        return (0.0, 0.0);
    }
    let mean = sum / f64::from(count);
    let var = (sum2 / f64::from(count) - mean * mean).max(0.0);
    (mean as f32, libm::sqrt(var) as f32)
}

/// Peak-to-side-lobe ratio of `value` (0 when the side lobes carry no spread at all).
pub(crate) fn psr(value: f32, stats: (f32, f32)) -> f32 {
    let (mean, std) = stats;
    if std > f32::MIN_POSITIVE && value.is_finite() {
        ((value - mean) / std).max(0.0)
    } else {
        0.0
    }
}

/// Quality 0..=100, linear in the peak-to-side-lobe ratio between the two named points.
pub(crate) fn quality_from_psr(psr: f32) -> u8 {
    let q = (psr - PSR_AT_QUALITY_0) / (PSR_AT_QUALITY_100 - PSR_AT_QUALITY_0) * 100.0;
    if q.is_finite() {
        libm::roundf(q.clamp(0.0, 100.0)) as u8
    } else {
        0
    }
}

/// The peak-to-side-lobe ratio that maps to `quality`.
pub(crate) fn psr_for_quality(quality: u8) -> f32 {
    PSR_AT_QUALITY_0 + f32::from(quality) / 100.0 * (PSR_AT_QUALITY_100 - PSR_AT_QUALITY_0)
}

/// Vertex offset (-0.5..=0.5 bins) of the parabola through three neighbouring samples.
pub(crate) fn parabolic_offset(left: f32, centre: f32, right: f32) -> f32 {
    let den = left - 2.0 * centre + right;
    if den < 0.0 && den.is_finite() {
        (0.5 * (left - right) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Tracker state of the tracked extraction (lags in bins).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Tracker {
    pub track: Option<Track>,
    pub pending: Option<Pending>,
    /// The paper rule's previous bin.
    pub paper_previous_bin: Option<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Track {
    pub lag_bins: f32,
    pub misses: u32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pending {
    pub lag_bins: f32,
    pub frames: u32,
}

/// What the tracker decided for this frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Decision {
    /// Report this candidate, detected (it is now the track).
    Detected(Candidate),
    /// Report this candidate as the best guess, not detected.
    Weak(Candidate),
    /// Nothing usable in the gate: keep reporting the track's lag, not detected.
    Coast(f32),
}

impl Tracker {
    /// One frame's decision from the sorted candidates, their PSRs and the gate half-width (bins)
    /// for the current track. `refined` gives the sub-sample lag of a candidate.
    pub(crate) fn decide(
        &mut self,
        candidates: &[Candidate],
        psrs: &[f32],
        detect_psr: f32,
        gate_bins: impl Fn(u32) -> f32,
    ) -> Decision {
        let Some(track) = self.track else {
            self.pending = None;
            return match candidates.first() {
                Some(&best) if psrs[0] >= detect_psr => {
                    self.track = Some(Track { lag_bins: best.index as f32, misses: 0 });
                    Decision::Detected(best)
                }
                Some(&best) => Decision::Weak(best),
                None => Decision::Coast(0.0),
            };
        };
        let gate = gate_bins(track.misses);
        let near = |index: usize, lag: f32| libm::fabsf(index as f32 - lag) <= gate;
        let inside = candidates.iter().zip(psrs).find(|(c, _)| near(c.index, track.lag_bins));
        let outside = candidates.iter().zip(psrs).find(|(c, _)| !near(c.index, track.lag_bins));

        if let Some((&out, &out_psr)) = outside {
            let stronger = inside.is_none_or(|(c, _)| out.value > JUMP_VALUE_RATIO * c.value);
            if out_psr >= detect_psr && stronger {
                let frames = match self.pending {
                    Some(p) if near(out.index, p.lag_bins) => p.frames + 1,
                    _ => 1,
                };
                self.pending = Some(Pending { lag_bins: out.index as f32, frames });
                if frames >= REACQUIRE_FRAMES {
                    self.pending = None;
                    self.track = Some(Track { lag_bins: out.index as f32, misses: 0 });
                    return Decision::Detected(out);
                }
            } else {
                self.pending = None;
            }
        } else {
            self.pending = None;
        }

        match inside {
            Some((&c, &p)) if p >= detect_psr => {
                self.track = Some(Track { lag_bins: c.index as f32, misses: 0 });
                Decision::Detected(c)
            }
            other => {
                let misses = track.misses + 1;
                self.track = (misses <= MAX_MISSES).then_some(Track { misses, ..track });
                match other {
                    Some((&c, _)) => Decision::Weak(c),
                    None => Decision::Coast(track.lag_bins),
                }
            }
        }
    }

    /// Stores the refined lag of the current track (after `decide` returned `Detected`).
    pub(crate) fn set_track_lag(&mut self, lag_bins: f32) {
        if let Some(t) = self.track.as_mut() {
            t.lag_bins = lag_bins;
        }
    }
}

/// The paper rule: of the top bins, the one nearest the previous choice (the largest if none).
pub(crate) fn paper_choice(top: [Option<usize>; 3], previous: Option<usize>) -> Option<usize> {
    let first = top[0]?;
    let Some(prev) = previous else {
        return Some(first);
    };
    let mut best = first;
    for t in top.iter().flatten() {
        if t.abs_diff(prev) < best.abs_diff(prev) {
            best = *t;
        }
    }
    Some(best)
}
