//! PROPSONAR_DELAY_SERIES both ways: cut the estimator's delay series (lag range, max-pooled,
//! 8-bit quantised) into messages, and rebuild it on the receiver for a live delay-time heatmap.
//! No heap: the sender borrows the series, the receiver has a fixed capacity.

use core::fmt;

use crate::propsonar::PROPSONAR_DELAY_SERIES_DATA;

/// Elements one message carries (the size of PROPSONAR_DELAY_SERIES.data).
pub const SLICE_CAPACITY: usize = 128;
/// Largest quantisation level.
const LEVEL_MAX: f32 = 255.0;

/// Which part of the delay series is sent and how coarsely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DelaySeriesLayout {
    /// Lag (samples) of element 0.
    pub first_lag: u16,
    /// Lags per element (max-pooled), at least 1.
    pub lag_step: u8,
    /// Elements in a transmitted series.
    pub total_len: u16,
}

impl DelaySeriesLayout {
    /// The layout covering lags `min_lag..max_lag` (samples, end exclusive) with at most
    /// `max_elements` elements: the smallest lag_step that fits, capped at 255.
    pub fn covering(min_lag: usize, max_lag: usize, max_elements: usize) -> Self {
        let span = max_lag.saturating_sub(min_lag).max(1);
        let max_elements = max_elements.clamp(1, usize::from(u16::MAX));
        let step = span.div_ceil(max_elements).clamp(1, usize::from(u8::MAX));
        let total = span.div_ceil(step).min(usize::from(u16::MAX));
        Self {
            first_lag: u16::try_from(min_lag).unwrap_or(u16::MAX),
            lag_step: step as u8,
            total_len: total as u16,
        }
    }

    /// Messages one series takes.
    pub fn slices(&self) -> usize {
        usize::from(self.total_len).div_ceil(SLICE_CAPACITY)
    }

    /// Lag range (samples, end exclusive) element `j` pools.
    pub fn lags_of(&self, j: usize) -> core::ops::Range<usize> {
        let start = usize::from(self.first_lag) + j * usize::from(self.lag_step.max(1));
        start..start + usize::from(self.lag_step.max(1))
    }
}

/// Element `j` of `series` under `layout`: the largest finite value over its lags, None when
/// none of its lags is inside the series or finite.
fn pooled(layout: &DelaySeriesLayout, series: &[f32], j: usize) -> Option<f32> {
    let lags = layout.lags_of(j);
    let end = lags.end.min(series.len());
    series.get(lags.start.min(end)..end)?.iter().copied().filter(|v| v.is_finite()).reduce(f32::max)
}

/// Cuts one delay series into PROPSONAR_DELAY_SERIES messages (an iterator, no heap).
#[derive(Debug, Clone)]
pub struct DelaySeriesSlices<'a> {
    layout: DelaySeriesLayout,
    series: &'a [f32],
    header: PROPSONAR_DELAY_SERIES_DATA,
    next_offset: usize,
}

impl<'a> DelaySeriesSlices<'a> {
    /// Slices `series` (index i = lag i samples) with `layout`. The quantisation range is the
    /// min and max over the transmitted elements; elements outside the series are sent as the min.
    pub fn new(
        layout: DelaySeriesLayout,
        series: &'a [f32],
        sequence: u16,
        time_boot_ms: u32,
        sample_rate_hz: u32,
    ) -> Self {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for j in 0..usize::from(layout.total_len) {
            if let Some(v) = pooled(&layout, series, j) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if lo > hi {
            (lo, hi) = (0.0, 0.0);
        }
        let header = PROPSONAR_DELAY_SERIES_DATA {
            time_boot_ms,
            sample_rate_hz,
            value_min: lo,
            value_max: hi,
            sequence,
            first_lag: layout.first_lag,
            lag_step: layout.lag_step.max(1),
            total_len: layout.total_len,
            offset: 0,
            count: 0,
            data: [0; SLICE_CAPACITY],
        };
        Self { layout, series, header, next_offset: 0 }
    }
}

impl Iterator for DelaySeriesSlices<'_> {
    type Item = PROPSONAR_DELAY_SERIES_DATA;

    fn next(&mut self) -> Option<Self::Item> {
        let total = usize::from(self.layout.total_len);
        if self.next_offset >= total {
            return None;
        }
        let count = (total - self.next_offset).min(SLICE_CAPACITY);
        let mut msg = self.header.clone();
        msg.offset = self.next_offset as u16;
        msg.count = count as u8;
        let range = msg.value_max - msg.value_min;
        for (k, level) in msg.data[..count].iter_mut().enumerate() {
            let v =
                pooled(&self.layout, self.series, self.next_offset + k).unwrap_or(msg.value_min);
            *level = if range > 0.0 { quantise((v - msg.value_min) / range) } else { 0 };
        }
        self.next_offset += count;
        Some(msg)
    }
}

/// Level 0..=255 for a fraction 0..=1 (rounded, clamped).
fn quantise(fraction: f32) -> u8 {
    let level = fraction * LEVEL_MAX + 0.5;
    if level.is_nan() || level <= 0.0 {
        0
    } else if level >= LEVEL_MAX {
        u8::MAX
    } else {
        level as u8
    }
}

/// Value of quantisation level `level` in a message.
pub fn dequantise(msg: &PROPSONAR_DELAY_SERIES_DATA, level: u8) -> f32 {
    // lerp written so levels 0 and 255 give value_min and value_max exactly
    let t = f32::from(level) / LEVEL_MAX;
    msg.value_min * (1.0 - t) + msg.value_max * t
}

/// Why a slice was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssembleError {
    /// The series has more elements than the assembler holds.
    TooLong {
        /// Elements in the series.
        total_len: u16,
        /// Assembler capacity.
        capacity: usize,
    },
    /// offset + count runs past total_len, or count exceeds the data array.
    BadSlice {
        /// Slice offset.
        offset: u16,
        /// Slice count.
        count: u8,
    },
}

impl fmt::Display for AssembleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooLong { total_len, capacity } => {
                write!(f, "delay series of {total_len} elements exceeds capacity {capacity}")
            }
            Self::BadSlice { offset, count } => {
                write!(f, "delay series slice offset {offset} count {count} out of bounds")
            }
        }
    }
}

impl core::error::Error for AssembleError {}

/// Rebuilds delay series from slices; holds up to `N` elements. A slice of a new sequence (or
/// layout) starts a new series; a series is complete once every element arrived.
#[derive(Debug, Clone)]
pub struct DelaySeriesAssembler<const N: usize> {
    values: [f32; N],
    received: [bool; N],
    received_count: usize,
    current: Option<PROPSONAR_DELAY_SERIES_DATA>,
    dropped_incomplete: u32,
}

impl<const N: usize> Default for DelaySeriesAssembler<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> DelaySeriesAssembler<N> {
    /// An empty assembler.
    pub const fn new() -> Self {
        Self {
            values: [0.0; N],
            received: [false; N],
            received_count: 0,
            current: None,
            dropped_incomplete: 0,
        }
    }

    /// Takes one slice; returns true when its series is now complete.
    pub fn push(&mut self, msg: &PROPSONAR_DELAY_SERIES_DATA) -> Result<bool, AssembleError> {
        let total = usize::from(msg.total_len);
        if total > N {
            return Err(AssembleError::TooLong { total_len: msg.total_len, capacity: N });
        }
        let offset = usize::from(msg.offset);
        let count = usize::from(msg.count);
        if count > SLICE_CAPACITY || offset + count > total {
            return Err(AssembleError::BadSlice { offset: msg.offset, count: msg.count });
        }
        let same_series = self.current.as_ref().is_some_and(|c| {
            c.sequence == msg.sequence
                && c.total_len == msg.total_len
                && c.first_lag == msg.first_lag
                && c.lag_step == msg.lag_step
        });
        if !same_series {
            if self.current.is_some() && !self.is_complete() {
                self.dropped_incomplete = self.dropped_incomplete.wrapping_add(1);
            }
            self.received = [false; N];
            self.received_count = 0;
            self.current = Some(msg.clone());
        }
        for (k, &level) in msg.data[..count].iter().enumerate() {
            let j = offset + k;
            self.values[j] = dequantise(msg, level);
            if !self.received[j] {
                self.received[j] = true;
                self.received_count += 1;
            }
        }
        Ok(self.is_complete())
    }

    /// True when every element of the current series has arrived.
    pub fn is_complete(&self) -> bool {
        self.current.as_ref().is_some_and(|c| self.received_count == usize::from(c.total_len))
    }

    /// Series started but replaced before they were complete.
    pub const fn dropped_incomplete(&self) -> u32 {
        self.dropped_incomplete
    }

    /// Sequence number of the current series.
    pub fn sequence(&self) -> Option<u16> {
        self.current.as_ref().map(|c| c.sequence)
    }

    /// The current series' elements (dequantised; elements not received yet are 0).
    pub fn values(&self) -> &[f32] {
        let len = self.current.as_ref().map_or(0, |c| usize::from(c.total_len));
        &self.values[..len]
    }

    /// Delay in seconds at the centre of element `j` of the current series.
    pub fn delay_s(&self, j: usize) -> Option<f32> {
        let c = self.current.as_ref()?;
        if c.sample_rate_hz == 0 {
            return None;
        }
        let step = f32::from(c.lag_step.max(1));
        let lag = f32::from(c.first_lag) + (j as f32 + 0.5) * step - 0.5;
        Some(lag / c.sample_rate_hz as f32)
    }
}
