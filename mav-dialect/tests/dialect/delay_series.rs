//! PROPSONAR_DELAY_SERIES: slicing and max-pooling checked against a naive reference, and the
//! receiver rebuilding the series from slices in any order.

use propsonar_dialect::delay_series::{
    dequantise, AssembleError, DelaySeriesAssembler, DelaySeriesLayout, DelaySeriesSlices,
    SLICE_CAPACITY,
};

fn series() -> Vec<f32> {
    (0..1000).map(|i| ((i as f32) * 0.013).cos() * 0.3 + if i == 333 { 2.0 } else { 0.0 }).collect()
}

/// Naive pooled element: max over the element's lags, straight from the definition.
fn naive(series: &[f32], layout: &DelaySeriesLayout, j: usize) -> f32 {
    let start = usize::from(layout.first_lag) + j * usize::from(layout.lag_step);
    (start..start + usize::from(layout.lag_step))
        .filter_map(|lag| series.get(lag).copied())
        .fold(f32::NEG_INFINITY, f32::max)
}

#[test]
fn layout_covers_the_lag_range_with_the_smallest_step() {
    let l = DelaySeriesLayout::covering(14, 614, 128);
    assert_eq!((l.first_lag, l.lag_step, l.total_len), (14, 5, 120));
    assert_eq!(l.slices(), 1);
    let fine = DelaySeriesLayout::covering(0, 300, 1000);
    assert_eq!((fine.lag_step, fine.total_len, fine.slices()), (1, 300, 3));
}

#[test]
fn slices_rebuild_the_pooled_series_within_one_quantisation_step() {
    let s = series();
    let layout = DelaySeriesLayout::covering(10, 910, 300);
    let slices: Vec<_> = DelaySeriesSlices::new(layout, &s, 7, 1000, 48_000).collect();
    assert_eq!(slices.len(), 3);
    assert_eq!(slices.iter().map(|m| usize::from(m.count)).sum::<usize>(), 300);
    let mut rx = DelaySeriesAssembler::<512>::new();
    // out of order: the receiver places slices by offset
    for m in slices.iter().rev() {
        let complete = rx.push(m).expect("fits");
        assert_eq!(complete, std::ptr::eq(m, &slices[0]));
    }
    let lo = slices[0].value_min;
    let hi = slices[0].value_max;
    let step = (hi - lo) / 255.0;
    assert_eq!(rx.values().len(), 300);
    for (j, &v) in rx.values().iter().enumerate() {
        let expected = naive(&s, &layout, j);
        assert!((v - expected).abs() <= step / 2.0 + 1e-6, "element {j}: {v} vs {expected}");
    }
    // the echo peak (lag 333) lands in element (333 - 10) / 3 and is the series maximum
    let peak = (0..300).max_by(|&a, &b| rx.values()[a].total_cmp(&rx.values()[b]));
    assert_eq!(peak, Some((333 - 10) / 3));
    assert_eq!(rx.sequence(), Some(7));
    let d = rx.delay_s(0).expect("sample rate known");
    assert!((d - 11.0 / 48_000.0).abs() < 1e-9, "element 0 centre = lag 11");
}

#[test]
fn quantisation_uses_the_full_range() {
    let s = series();
    let layout = DelaySeriesLayout::covering(0, 1000, 128);
    let m = DelaySeriesSlices::new(layout, &s, 0, 0, 48_000).next().expect("one slice");
    assert!(m.data[..usize::from(m.count)].contains(&0));
    assert!(m.data[..usize::from(m.count)].contains(&255));
    assert_eq!(dequantise(&m, 255), m.value_max);
    assert_eq!(dequantise(&m, 0), m.value_min);
    assert!(m.data[usize::from(m.count)..].iter().all(|&b| b == 0));
}

#[test]
fn lags_past_the_series_end_are_sent_as_the_minimum() {
    let short: Vec<f32> = (0..50).map(|i| i as f32).collect();
    let layout = DelaySeriesLayout { first_lag: 0, lag_step: 1, total_len: 60 };
    let m = DelaySeriesSlices::new(layout, &short, 0, 0, 48_000).next().expect("slice");
    assert_eq!((m.value_min, m.value_max), (0.0, 49.0));
    assert!(m.data[50..60].iter().all(|&b| b == 0));
    assert_eq!(m.data[49], 255);
}

#[test]
fn a_new_sequence_replaces_an_incomplete_series() {
    let s = series();
    let layout = DelaySeriesLayout::covering(0, 300, 300);
    let a: Vec<_> = DelaySeriesSlices::new(layout, &s, 1, 0, 48_000).collect();
    let b: Vec<_> = DelaySeriesSlices::new(layout, &s, 2, 50, 48_000).collect();
    let mut rx = DelaySeriesAssembler::<300>::new();
    assert_eq!(rx.push(&a[0]), Ok(false));
    assert_eq!(rx.push(&b[0]), Ok(false));
    assert_eq!(rx.dropped_incomplete(), 1);
    assert_eq!(rx.push(&a[1]), Ok(false), "late slice of series 1 starts over");
    assert_eq!(rx.dropped_incomplete(), 2);
    for m in &b {
        rx.push(m).expect("fits");
    }
    assert!(rx.is_complete());
    assert_eq!(rx.sequence(), Some(2));
}

#[test]
fn bad_slices_are_refused() {
    let s = series();
    let layout = DelaySeriesLayout::covering(0, 300, 300);
    let mut m = DelaySeriesSlices::new(layout, &s, 1, 0, 48_000).next().expect("slice");
    let mut small = DelaySeriesAssembler::<100>::new();
    assert_eq!(small.push(&m), Err(AssembleError::TooLong { total_len: 300, capacity: 100 }));
    m.offset = 250;
    let mut rx = DelaySeriesAssembler::<300>::new();
    assert_eq!(rx.push(&m), Err(AssembleError::BadSlice { offset: 250, count: 128 }));
    m.offset = 0;
    m.count = (SLICE_CAPACITY + 1) as u8;
    assert!(rx.push(&m).is_err());
}
