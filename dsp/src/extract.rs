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
/// Quality from which an in-gate peak keeps the track (and a confirmed peak starts one): about
/// PSR 4.2, above the ~3 sigma largest of the side lobes.
pub(crate) const TRACK_QUALITY: u8 = 10;
/// Frames without an in-gate detection before the track counts as lost (about 0.5 s at
/// 2048/44.1k): it is still reported, but any confirmed peak may replace it.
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
    // Windows of (left, centre, right): no bounds check per bin.
    let Some(span) = signal.get(lo.wrapping_sub(1)..hi.saturating_add(2)) else { return 0 };
    for (offset, w) in span.windows(3).enumerate() {
        let (i, v) = (lo + offset, w[1]);
        if !(v > w[0] && v >= w[2]) {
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

/// Makes sure the strongest local maximum of `signal` in `lo..=hi` (the track's gate) is among the
/// candidates: a weak echo inside the gate must not be hidden by stronger maxima elsewhere. Keeps
/// `out` sorted; returns the new count.
pub(crate) fn include_gate_maximum(
    signal: &[f32],
    lo: usize,
    hi: usize,
    out: &mut [Candidate; MAX_CANDIDATES],
    count: usize,
) -> usize {
    let mut gate = [Candidate::default(); MAX_CANDIDATES];
    if lo > hi || local_maxima(signal, lo, hi, &mut gate) == 0 {
        return count;
    }
    let best = gate[0];
    if out[..count].iter().any(|c| c.index == best.index) {
        return count;
    }
    let count = if count == MAX_CANDIDATES { count - 1 } else { count };
    let mut pos = count;
    while pos > 0 && out[pos - 1].value < best.value {
        out[pos] = out[pos - 1];
        pos -= 1;
    }
    out[pos] = best;
    count + 1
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
    // The bins below and above the excluded range, in order (the same sums as one loop that
    // skips it, without a branch per bin).
    let end = signal.len().min(hi.saturating_add(1));
    let lo = lo.min(end);
    let below_end = exclude.0.clamp(lo, end);
    let below = lo..below_end;
    let above = exclude.1.saturating_add(1).clamp(below_end, end)..end;
    for range in [below, above] {
        for &v in &signal[range] {
            sum += f64::from(v);
            sum2 += f64::from(v) * f64::from(v);
            count += 1;
        }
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
    /// Frames since the last in-gate detection (saturates at `MAX_MISSES + 1`: the track is then
    /// "lost", still reported, and any confirmed detection replaces it).
    pub misses: u32,
}

impl Track {
    pub(crate) fn lost(&self) -> bool {
        self.misses > MAX_MISSES
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pending {
    pub lag_bins: f32,
    pub frames: u32,
}

/// PSR thresholds of the tracker: `detect_psr` makes an estimate `detected` and lets a live track
/// be abandoned; `track_psr` (lower) is enough to start, keep or replace a lost track, since a
/// track also needs `REACQUIRE_FRAMES` consistent frames to start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Thresholds {
    pub detect_psr: f32,
    pub track_psr: f32,
}

impl Thresholds {
    pub(crate) fn for_detect_quality(detect_quality: u8) -> Self {
        let detect_psr = psr_for_quality(detect_quality);
        Self { detect_psr, track_psr: psr_for_quality(TRACK_QUALITY).min(detect_psr) }
    }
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
    /// One frame's decision from the sorted candidates, their PSRs and the gate half-width (bins):
    /// one frame's worth of wall motion around the track.
    ///
    /// A new lag (the first track, or a jump away from the current one) is only taken after
    /// `REACQUIRE_FRAMES` consecutive detections at a consistent lag: a single frame's background
    /// maximum never moves the output. While a track exists, the output stays in its gate (the
    /// best in-gate candidate, detected or not, else the track's lag) even after it is lost; a
    /// lost track only stops requiring the jump candidate to beat an in-gate one.
    pub(crate) fn decide(
        &mut self,
        candidates: &[Candidate],
        psrs: &[f32],
        thresholds: Thresholds,
        gate: f32,
    ) -> Decision {
        let Thresholds { detect_psr, track_psr } = thresholds;
        let Some(track) = self.track else {
            return match candidates.first() {
                Some(&best) if psrs[0] >= track_psr => {
                    if self.confirm(best, gate) {
                        self.track = Some(Track { lag_bins: best.index as f32, misses: 0 });
                        Decision::Detected(best)
                    } else {
                        Decision::Weak(best)
                    }
                }
                Some(&best) => {
                    self.pending = None;
                    Decision::Weak(best)
                }
                None => {
                    self.pending = None;
                    Decision::Coast(0.0)
                }
            };
        };
        // Anything beyond the gate is a jump, taken only after `REACQUIRE_FRAMES` consistent
        // frames (so a wall that moved while its echo was weak is found again, and a single
        // background maximum never is).
        let near = |c: &Candidate| libm::fabsf(c.index as f32 - track.lag_bins) <= gate;
        let inside = candidates.iter().zip(psrs).find(|(c, _)| near(c));
        let outside = candidates.iter().zip(psrs).find(|(c, _)| !near(c));

        if let Some((&out, &out_psr)) = outside {
            let beats_inside = inside.is_none_or(|(c, _)| out.value > JUMP_VALUE_RATIO * c.value);
            // A live track yields only to a clear detection; a lost one to any confirmed track.
            let jump_psr = if track.lost() { track_psr } else { detect_psr };
            if beats_inside && out_psr >= jump_psr {
                if self.confirm(out, gate) {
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
            Some((&c, &p)) if p >= track_psr => {
                self.track = Some(Track { lag_bins: c.index as f32, misses: 0 });
                Decision::Detected(c)
            }
            other => {
                let misses = (track.misses + 1).min(MAX_MISSES + 1);
                self.track = Some(Track { misses, ..track });
                match other {
                    Some((&c, _)) => Decision::Weak(c),
                    None => Decision::Coast(track.lag_bins),
                }
            }
        }
    }

    /// Counts `c` towards a new track; true once it was seen `REACQUIRE_FRAMES` frames running
    /// within `gate` of the previous sighting (the pending count is then cleared).
    fn confirm(&mut self, c: Candidate, gate: f32) -> bool {
        let frames = match self.pending {
            Some(p) if libm::fabsf(c.index as f32 - p.lag_bins) <= gate => p.frames + 1,
            _ => 1,
        };
        if frames >= REACQUIRE_FRAMES {
            self.pending = None;
            true
        } else {
            self.pending = Some(Pending { lag_bins: c.index as f32, frames });
            false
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

#[cfg(test)]
mod tests {
    use super::*;

    const T: Thresholds = Thresholds { detect_psr: 6.6, track_psr: 4.2 };
    const GATE: f32 = 4.0;

    /// Feeds one frame of (lag, value, psr) candidates, strongest first.
    fn frame(t: &mut Tracker, cands: &[(usize, f32, f32)]) -> Decision {
        let mut cs = [Candidate::default(); MAX_CANDIDATES];
        let mut ps = [0.0f32; MAX_CANDIDATES];
        for (k, &(index, value, psr)) in cands.iter().enumerate() {
            cs[k] = Candidate { index, value };
            ps[k] = psr;
        }
        t.decide(&cs[..cands.len()], &ps[..cands.len()], T, GATE)
    }

    fn lag(d: Decision) -> f32 {
        match d {
            Decision::Detected(c) | Decision::Weak(c) => c.index as f32,
            Decision::Coast(l) => l,
        }
    }

    #[test]
    fn a_track_needs_consistent_frames_to_start() {
        let mut t = Tracker::default();
        assert!(matches!(frame(&mut t, &[(100, 1.0, 5.0)]), Decision::Weak(_)));
        assert!(matches!(frame(&mut t, &[(300, 1.0, 5.0)]), Decision::Weak(_)));
        assert!(matches!(frame(&mut t, &[(101, 1.0, 5.0)]), Decision::Weak(_)));
        assert!(matches!(frame(&mut t, &[(102, 1.0, 5.0)]), Decision::Weak(_)));
        assert!(matches!(frame(&mut t, &[(101, 1.0, 5.0)]), Decision::Detected(_)));
        assert_eq!(t.track.map(|k| k.lag_bins), Some(101.0));
    }

    #[test]
    fn weak_frames_and_single_outliers_do_not_move_a_track() {
        let mut t = Tracker::default();
        for _ in 0..REACQUIRE_FRAMES {
            frame(&mut t, &[(200, 1.0, 8.0)]);
        }
        // Many weak frames with background maxima elsewhere, even strong-looking single ones.
        for k in 0..40 {
            let junk = 50 + (k * 37) % 400;
            let d =
                frame(&mut t, &[(junk, 2.0, if k % 7 == 0 { 9.0 } else { 5.0 }), (201, 0.5, 2.0)]);
            assert!((lag(d) - 200.0).abs() <= GATE, "frame {k}: output left the track: {d:?}");
        }
    }

    #[test]
    fn a_clear_consistent_jump_is_followed() {
        let mut t = Tracker::default();
        for _ in 0..REACQUIRE_FRAMES {
            frame(&mut t, &[(200, 1.0, 8.0)]);
        }
        let mut followed = None;
        for k in 0..REACQUIRE_FRAMES + 1 {
            if let Decision::Detected(c) = frame(&mut t, &[(350, 3.0, 9.0), (200, 1.0, 3.0)]) {
                if c.index == 350 {
                    followed = Some(k);
                    break;
                }
            }
        }
        assert_eq!(followed, Some(REACQUIRE_FRAMES - 1));
    }

    #[test]
    fn a_lost_track_is_replaced_by_a_confirmed_weaker_peak() {
        let mut t = Tracker::default();
        for _ in 0..REACQUIRE_FRAMES {
            frame(&mut t, &[(200, 1.0, 8.0)]);
        }
        // The echo moved away while weak: only 4.2 < psr < 6.6 at 330 for many frames.
        let mut last = Decision::Coast(0.0);
        for _ in 0..(MAX_MISSES + 1 + REACQUIRE_FRAMES) {
            last = frame(&mut t, &[(330, 1.0, 5.0)]);
        }
        assert_eq!(last, Decision::Detected(Candidate { index: 330, value: 1.0 }));
    }
}
