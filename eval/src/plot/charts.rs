//! Line charts for the evaluation: panels of curves (error vs distance, step responses, the
//! paper's correlation figure), laid out in a grid and written as one PNG.

use std::path::Path;

use plotters::prelude::*;

use super::font::{ensure_font, FONT_FAMILY};
use super::PlotError;

/// One curve of a panel.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Line width in pixels; 0 draws markers only.
    pub width: u32,
}

/// One panel: axes, curves, optional vertical marker lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x axis label.
    pub x_desc: String,
    /// y axis label.
    pub y_desc: String,
    /// x range.
    pub x_range: (f64, f64),
    /// y range (`None`: from the data).
    pub y_range: Option<(f64, f64)>,
    /// Curves.
    pub curves: Vec<Curve>,
    /// Dashed vertical lines at these x (e.g. the true echo lags).
    pub markers_x: Vec<f64>,
    /// Dashed horizontal lines at these y (e.g. the 20 mm tolerance).
    pub markers_y: Vec<f64>,
}

/// A palette of distinguishable colours (Tableau 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Draws `panels` in a `rows` x `cols` grid, each panel `panel_px` pixels, with a figure title.
pub fn draw_panels(
    path: &Path,
    title: &str,
    rows: usize,
    cols: usize,
    panel_px: (u32, u32),
    panels: &[Panel],
) -> Result<(), PlotError> {
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::new(path, e);
    let size = (panel_px.0 * cols as u32, panel_px.1 * rows as u32 + 40);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (head, body) = root.split_vertically(40);
    head.titled(title, (FONT_FAMILY, 24)).map_err(|e| err(&e))?;
    let areas = body.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (y0, y1) = p.y_range.unwrap_or_else(|| {
        let ys =
            p.curves.iter().flat_map(|c| c.points.iter().map(|q| q.1)).filter(|v| v.is_finite());
        let (lo, hi) =
            ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
        if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        } else {
            (-1.0, 1.0)
        }
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT_FAMILY, 17))
        .margin(8)
        .x_label_area_size(38)
        .y_label_area_size(55)
        .build_cartesian_2d(p.x_range.0..p.x_range.1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .label_style((FONT_FAMILY, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let grey = RGBColor(120, 120, 120);
    for &x in &p.markers_x {
        chart.draw_series(DashedLineSeries::new(
            vec![(x, y0), (x, y1)],
            6,
            4,
            grey.stroke_width(1),
        ))?;
    }
    for &y in &p.markers_y {
        chart.draw_series(DashedLineSeries::new(
            vec![(p.x_range.0, y), (p.x_range.1, y)],
            6,
            4,
            grey.stroke_width(1),
        ))?;
    }
    let mut legend = false;
    for c in &p.curves {
        let color = c.color;
        let clipped = c.points.iter().map(|&(x, y)| (x, y.clamp(y0, y1)));
        let series = if c.width == 0 {
            chart.draw_series(clipped.map(|q| Circle::new(q, 3, color.filled())))?
        } else {
            chart.draw_series(LineSeries::new(clipped, color.stroke_width(c.width)))?
        };
        if !c.label.is_empty() {
            legend = true;
            series.label(c.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
            });
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_FAMILY, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}
