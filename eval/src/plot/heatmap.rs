//! The delay-time heatmap (the paper's delay-timeseries figures): time on x, echo lag on y, colour
//! = |delay series| normalised per frame, with the estimates (dots) and the truth (line) on top.

use std::path::Path;

use plotters::prelude::*;

use super::colormap::viridis;
use super::font::{ensure_font, FONT_FAMILY};
use super::PlotError;

/// |delay series| of every frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DelayHeatmap {
    /// Time of each frame (s).
    pub frame_times_s: Vec<f64>,
    /// Lag bin i <-> lag i / sample_rate_hz.
    pub sample_rate_hz: f64,
    /// Lags kept per frame.
    pub bins: usize,
    /// One row of `bins` magnitudes per frame.
    pub rows: Vec<Vec<f32>>,
}

/// What to draw over the heatmap.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// (time_s, delay_s) of the estimates.
    pub estimates: Vec<(f64, f64)>,
    /// (time_s, delay_s) of the true echo lag.
    pub truth: Vec<(f64, f64)>,
    /// Lags below this (s) are left out of the per-frame normalisation (the zero-lag peak).
    pub min_lag_s: f64,
}

/// Writes the heatmap PNG (1200 x 700).
pub fn draw_heatmap(
    path: &Path,
    title: &str,
    map: &DelayHeatmap,
    overlay: &Overlay,
) -> Result<(), PlotError> {
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::new(path, e);
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let t_end = map.frame_times_s.last().copied().unwrap_or(1.0).max(1e-3);
    let t_start = map.frame_times_s.first().copied().unwrap_or(0.0).min(t_end - 1e-3);
    let lag_max_ms = map.bins as f64 / map.sample_rate_hz * 1e3;
    let mut chart = lag_chart(&root, (title, 22), t_start..t_end, lag_max_ms, "time (s)")
        .map_err(|e| err(&e))?;

    // Pixels: nearest frame and lag bin; each frame normalised to its own maximum above min_lag.
    let min_bin = ((overlay.min_lag_s * map.sample_rate_hz).ceil() as usize).min(map.bins);
    let scale: Vec<f32> = map
        .rows
        .iter()
        .map(|r| r[min_bin..].iter().copied().fold(0.0f32, f32::max).max(f32::MIN_POSITIVE))
        .collect();
    {
        let area = chart.plotting_area().strip_coord_spec();
        let (w, h) = area.dim_in_pixel();
        let frames = map.rows.len();
        if frames > 0 && map.bins > 0 {
            for px in 0..w {
                let t = t_start + (t_end - t_start) * (f64::from(px) + 0.5) / f64::from(w);
                let f = map.frame_times_s.partition_point(|&x| x < t).min(frames - 1);
                for py in 0..h {
                    let bin =
                        (((f64::from(h - 1 - py) + 0.5) / f64::from(h)) * map.bins as f64) as usize;
                    let v = f64::from(map.rows[f][bin.min(map.bins - 1)] / scale[f]);
                    area.draw_pixel((px as i32, py as i32), &viridis(v)).map_err(|e| err(&e))?;
                }
            }
        }
    }
    if !overlay.truth.is_empty() {
        chart
            .draw_series(LineSeries::new(
                overlay.truth.iter().map(|&(t, d)| (t, d * 1e3)),
                RED.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label("truth")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    chart
        .draw_series(
            overlay.estimates.iter().map(|&(t, d)| Circle::new((t, d * 1e3), 2, WHITE.filled())),
        )
        .map_err(|e| err(&e))?
        .label("estimates")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, WHITE.filled()));
    dark_legend(&mut chart).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// The legend box of the dark (viridis) plots: translucent black, white text, upper right.
pub(crate) fn dark_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(BLACK.mix(0.6))
        .label_font((FONT_FAMILY, 15, &WHITE))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
}

/// A chart with f64 axes both ways.
pub(crate) type LagChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The axes of a lag map (this heatmap, plot::look_map): `x` across, echo lag 0..`lag_max_ms`
/// up, no mesh; `title` with its font size.
pub(crate) fn lag_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: (&str, u32),
    x: std::ops::Range<f64>,
    lag_max_ms: f64,
    x_desc: &str,
) -> Result<LagChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(root)
        .caption(title.0, (FONT_FAMILY, title.1))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x, 0.0..lag_max_ms)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .y_desc("echo lag (ms)")
        .label_style((FONT_FAMILY, 15))
        .draw()?;
    Ok(chart)
}
