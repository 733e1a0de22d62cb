//! Heat maps over a grid, each with its colour bar.

use std::path::Path;

use plotters::prelude::*;

use super::plot::{err, register_fonts};
use super::{OutputError, Result};

/// One panel of [`plot_heat_maps`]: a value at every (x, y) of a grid.
#[derive(Debug, Clone)]
pub struct HeatMap<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub xs: &'a [f64],
    pub ys: &'a [f64],
    /// Row-major by y: `values[iy * xs.len() + ix]`.
    pub values: Vec<f64>,
    /// Colour by log10 of the value (positive values only).
    pub log_colour: bool,
    /// Cells outlined in red (e.g. past a threshold).
    pub outlined: Vec<bool>,
    /// Named points drawn on top (label, x, y).
    pub markers: &'a [(String, f64, f64)],
}

/// Heat maps side by side, each with its colour bar.
pub fn plot_heat_maps(path: &Path, panels: &[HeatMap]) -> Result<()> {
    use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
    register_fonts();
    let width = 700 * panels.len() as u32;
    let root = BitMapBackend::new(path, (width, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        let (nx, ny) = (panel.xs.len(), panel.ys.len());
        if !(nx > 0 && ny > 0 && panel.values.len() == nx * ny) {
            return Err(OutputError::Empty("heat map: the values do not fill the grid"));
        }
        let scale = |v: f64| if panel.log_colour { v.max(f64::MIN_POSITIVE).log10() } else { v };
        let (lo, hi) = panel
            .values
            .iter()
            .map(|&v| scale(v))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let colour = |v: f64| ViridisRGB.get_color(((scale(v) - lo) / span).clamp(0.0, 1.0) as f32);
        // Cell edges halfway between grid points (a single point gets a cell ±5% wide).
        let edges = |g: &[f64]| -> Vec<f64> {
            let n = g.len();
            if n == 1 {
                let h = 0.05 * g[0].abs().max(1e-9);
                return vec![g[0] - h, g[0] + h];
            }
            let mut e = Vec::with_capacity(n + 1);
            e.push(g[0] - 0.5 * (g[1] - g[0]));
            e.extend((1..n).map(|i| 0.5 * (g[i - 1] + g[i])));
            e.push(g[n - 1] + 0.5 * (g[n - 1] - g[n - 2]));
            e
        };
        let (ex, ey) = (edges(panel.xs), edges(panel.ys));
        let (main, bar) = area.split_horizontally(600);
        let mut chart = ChartBuilder::on(&main)
            .caption(panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(ex[0]..ex[nx], ey[0]..ey[ny])
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(err)?;
        chart
            .draw_series((0..ny).flat_map(|iy| {
                let (ex, ey) = (&ex, &ey);
                (0..nx).map(move |ix| {
                    let v = panel.values[iy * nx + ix];
                    Rectangle::new([(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])], colour(v).filled())
                })
            }))
            .map_err(err)?;
        chart
            .draw_series((0..ny).flat_map(|iy| {
                let (ex, ey) = (&ex, &ey);
                (0..nx).filter(move |&ix| panel.outlined.get(iy * nx + ix).copied().unwrap_or(false)).map(
                    move |ix| {
                        Rectangle::new([(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])], RED.stroke_width(2))
                    },
                )
            }))
            .map_err(err)?;
        for (label, x, y) in panel.markers {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((*x, *y))
                        + Circle::new((0, 0), 5, WHITE.filled())
                        + Circle::new((0, 0), 5, BLACK.stroke_width(2))
                        + Text::new(label.clone(), (7, -7), ("sans-serif", 14).into_font().color(&WHITE)),
                ))
                .map_err(err)?;
        }
        // The bar's axis is in the colour's own units; labels show the value.
        let log = panel.log_colour;
        let label = move |v: &f64| if log { format!("{:.0}", 10f64.powf(*v)) } else { format!("{v:.0}") };
        let mut bar_chart = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(50)
            .margin_right(5)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, lo..lo + span)
            .map_err(err)?;
        bar_chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_formatter(&label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        let steps = 100;
        bar_chart
            .draw_series((0..steps).map(|k| {
                let a = lo + span * k as f64 / steps as f64;
                let b = lo + span * (k + 1) as f64 / steps as f64;
                let c = ViridisRGB.get_color(((k as f64 + 0.5) / steps as f64) as f32);
                Rectangle::new([(0.0, a), (1.0, b)], c.filled())
            }))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}
