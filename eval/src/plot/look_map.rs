//! The look-direction map of an array: look azimuth on x, echo lag on y, colour = |delay series|
//! of the beam looking that way (normalised to the map's maximum above a minimum lag), with
//! labelled markers (the true echo, the ambient source's echo).

use std::path::Path;

use plotters::prelude::*;

use super::colormap::viridis;
use super::font::ensure_font;
use super::heatmap::{dark_legend, lag_chart};
use super::PlotError;

/// |delay series| per look azimuth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LookMap {
    /// Look azimuth of each column (deg, ascending).
    pub azimuths_deg: Vec<f64>,
    /// Lag bin i <-> lag i / sample_rate_hz.
    pub sample_rate_hz: f64,
    /// One series of equal length per azimuth.
    pub columns: Vec<Vec<f32>>,
    /// Lags below this (s) are left out of the normalisation (the direct sound's peak).
    pub min_lag_s: f64,
}

/// A labelled point drawn over the map: (azimuth deg, lag s).
#[derive(Debug, Clone)]
pub struct Marker {
    pub label: String,
    pub azimuth_deg: f64,
    pub lag_s: f64,
    pub color: RGBColor,
}

/// Writes the map PNG (`size` pixels).
pub fn draw_look_map(
    path: &Path,
    title: &str,
    map: &LookMap,
    markers: &[Marker],
    size: (u32, u32),
) -> Result<(), PlotError> {
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::new(path, e);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (a0, a1) = (
        map.azimuths_deg.first().copied().unwrap_or(-90.0),
        map.azimuths_deg
            .last()
            .copied()
            .unwrap_or(90.0)
            .max(map.azimuths_deg.first().copied().unwrap_or(-90.0) + 1.0),
    );
    let bins = map.columns.first().map_or(0, Vec::len);
    let lag_max_ms = (bins as f64 / map.sample_rate_hz * 1e3).max(1e-3);
    let mut chart =
        lag_chart(&root, (title, 20), a0..a1, lag_max_ms, "look azimuth (deg, + right)")
            .map_err(|e| err(&e))?;
    let min_bin = ((map.min_lag_s * map.sample_rate_hz).ceil() as usize).min(bins);
    let peak = map
        .columns
        .iter()
        .flat_map(|c| c[min_bin..].iter().copied())
        .fold(0.0f32, f32::max)
        .max(f32::MIN_POSITIVE);
    {
        let area = chart.plotting_area().strip_coord_spec();
        let (w, h) = area.dim_in_pixel();
        let cols = map.columns.len();
        if cols > 0 && bins > 0 {
            for px in 0..w {
                let az = a0 + (a1 - a0) * (f64::from(px) + 0.5) / f64::from(w);
                let c = map.azimuths_deg.partition_point(|&x| x < az).min(cols - 1);
                for py in 0..h {
                    let bin =
                        (((f64::from(h - 1 - py) + 0.5) / f64::from(h)) * bins as f64) as usize;
                    let v = f64::from(map.columns[c][bin.min(bins - 1)] / peak).min(1.0);
                    area.draw_pixel((px as i32, py as i32), &viridis(v)).map_err(|e| err(&e))?;
                }
            }
        }
    }
    for m in markers {
        let color = m.color;
        chart
            .draw_series(std::iter::once(Cross::new(
                (m.azimuth_deg, m.lag_s * 1e3),
                8,
                color.stroke_width(3),
            )))
            .map_err(|e| err(&e))?
            .label(m.label.as_str())
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, color.stroke_width(3)));
    }
    dark_legend(&mut chart).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}
