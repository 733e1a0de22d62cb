//! Writing results: `pis.json`, the CSV time series, PNG plots and the sweep's Markdown table.
//! Text in plots uses the DejaVu Sans font embedded by the `dejavu` crate, so no system fonts are
//! needed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use serde::Serialize;

use crate::sim::drop::Sample;

/// Why a result could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("writing {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("writing {path}: {source}")]
    Csv { path: String, source: csv::Error },
    #[error("serialising a result: {0}")]
    Json(#[from] serde_json::Error),
    #[error("plotting: {0}")]
    Plot(String),
    #[error("nothing to write: {0}")]
    Empty(&'static str),
}

pub type Result<T, E = ReportError> = std::result::Result<T, E>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io { path: path.display().to_string(), source }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> ReportError + '_ {
    move |source| ReportError::Csv { path: path.display().to_string(), source }
}
use crate::sim::pis::{Extras, PerformanceIndices};

/// One row of `flywheel-hil bearing`.
#[derive(Debug, Clone, Serialize)]
pub struct BearingRow {
    pub preload_n: f64,
    pub speed_rev_per_min: f64,
    pub radial_stiffness_n_per_m: f64,
    pub axial_stiffness_n_per_m: f64,
    pub contact_angle_inner_deg: f64,
    pub contact_angle_outer_deg: f64,
}

/// The `pis.json` document.
#[derive(Debug, Clone, Serialize)]
pub struct PisDocument<'a> {
    pub case: &'a str,
    pub pis: &'a PerformanceIndices,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub extras: &'a Extras,
}

/// The PI rows of the paper's tables: JSON key and row label.
pub const PI_ROWS: [(&str, &str); 14] = [
    ("peak_normal_force_n", "(1) Peak normal force (N)"),
    ("peak_impulse_n_s", "(2) Peak impulse (N s)"),
    ("min_mb_air_gap_mm", "(3) Min. air gap at MBs (mm)"),
    ("final_whirl_rev_per_min", "(4) Final whirl rate (rev/min)"),
    ("max_drag_power_w", "(5) Max. power loss, drag (W)"),
    ("max_rub_power_w", "(6) Max. power loss, rub (W)"),
    ("max_total_power_w", "(7) Max. total power loss (W)"),
    ("drag_heat_j", "(8) Max. heat energy, drag (J)"),
    ("rub_heat_j", "(9) Max. heat energy, rub (J)"),
    ("total_heat_j", "(10) Max. total heat energy (J)"),
    ("dt_inner_race_c", "(11) Thermal growth ΔT_i (°C)"),
    ("dt_inner_lubricant_c", "(12) Thermal growth ΔT_Li (°C)"),
    ("dt_ball_c", "(13) Thermal growth ΔT_b (°C)"),
    ("dt_outer_lubricant_c", "(14) Thermal growth ΔT_Le (°C)"),
];

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").map_err(io(path))
}

/// A row of a CSV time series: its serialised fields, then one column per thermal node.
pub trait CsvRow: Serialize {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2];
}

impl CsvRow for Sample {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2] {
        &self.temperatures_c
    }
}

impl CsvRow for crate::rig::GroundTruth {
    fn temperatures_c(&self) -> &[[f64; crate::model::flywheel::NT]; 2] {
        &self.sample.temperatures_c
    }
}

/// Flattens a serialised row into (column, text) pairs; arrays become `name_0`, `name_1`, ….
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}_{k}") };
                flatten(&name, x, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}_{i}"), x, out);
            }
        }
        serde_json::Value::Number(n) => out.push((prefix.into(), n.to_string())),
        serde_json::Value::Bool(b) => out.push((prefix.into(), b.to_string())),
        serde_json::Value::Null => out.push((prefix.into(), String::new())),
        serde_json::Value::String(s) => out.push((prefix.into(), s.clone())),
    }
}

/// The time series: the rows' named fields, then one column per thermal node
/// (`temp_top_T_s_c`, …, `temp_bottom_T_h_c`).
pub fn write_csv<R: CsvRow>(path: &Path, rows: &[R]) -> Result<()> {
    use crate::model::thermal::NODE_NAMES;
    let mut w = csv::Writer::from_path(path).map_err(csv_err(path))?;
    let mut cells = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        cells.clear();
        flatten("", &serde_json::to_value(r)?, &mut cells);
        for (side, temps) in ["top", "bottom"].iter().zip(r.temperatures_c()) {
            for (n, t) in NODE_NAMES.iter().zip(temps) {
                cells.push((format!("temp_{side}_{n}_c"), t.to_string()));
            }
        }
        if i == 0 {
            w.write_record(cells.iter().map(|c| c.0.as_str())).map_err(csv_err(path))?;
        }
        w.write_record(cells.iter().map(|c| c.1.as_str())).map_err(csv_err(path))?;
    }
    w.flush().map_err(io(path))?;
    Ok(())
}

/// A Markdown table in the paper's layout: PI rows, case columns.
pub fn pi_table_markdown(cases: &[(String, PerformanceIndices)]) -> String {
    let mut out = String::from("| PI |");
    for (name, _) in cases {
        out.push_str(&format!(" {name} |"));
    }
    out.push_str("\n|---|");
    for _ in cases {
        out.push_str("---:|");
    }
    out.push('\n');
    for (key, label) in PI_ROWS {
        out.push_str(&format!("| {label} |"));
        for (_, pis) in cases {
            let v = serde_json::to_value(pis).ok().and_then(|j| j.get(key).and_then(|x| x.as_f64()));
            match v {
                Some(x) => out.push_str(&format!(" {} |", format_pi(x))),
                None => out.push_str(" – |"),
            }
        }
        out.push('\n');
    }
    out
}

fn format_pi(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.4}")
    }
}

pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure would only cost the plots their labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err<E: std::fmt::Debug>(e: E) -> ReportError {
    ReportError::Plot(format!("{e:?}"))
}

/// The rotor orbit relative to each catcher bearing's centre, with the clearance circle
/// (as the paper's Fig. 10).
pub fn plot_orbits(path: &Path, samples: &[Sample], clearance_um: f64, title: &str) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (left, right) = root.split_horizontally(600);
    let lim = samples
        .iter()
        .flat_map(|s| [s.x_top_um.abs(), s.y_top_um.abs(), s.x_bottom_um.abs(), s.y_bottom_um.abs()])
        .fold(clearance_um, f64::max)
        * 1.1;
    for (area, name, top) in [(left, "top", true), (right, "bottom", false)] {
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("{title}: rotor orbit at {name} catcher bearing"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(err)?;
        chart.configure_mesh().x_desc("x (µm)").y_desc("y (µm)").draw().map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                (0..=360).map(|k| {
                    let a = (k as f64).to_radians();
                    (clearance_um * a.cos(), clearance_um * a.sin())
                }),
                RED.stroke_width(2),
            ))
            .map_err(err)?
            .label("catcher clearance")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| {
                    if top {
                        (s.x_top_um, s.y_top_um)
                    } else {
                        (s.x_bottom_um, s.y_bottom_um)
                    }
                }),
                BLUE.mix(0.6),
            ))
            .map_err(err)?
            .label("rotor centre")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One signal of [`plot_series`]: its label and how to read it from a sample.
pub type Series<'a> = (&'a str, fn(&Sample) -> f64);

/// Several signals against time in one chart.
pub fn plot_series(
    path: &Path,
    samples: &[Sample],
    title: &str,
    y_desc: &str,
    series: &[Series],
) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_max = samples.last().map(|s| s.t_s).unwrap_or(1.0).max(1e-9);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in samples {
        for (_, f) in series {
            let v = f(s);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        lo -= 1.0;
        hi += 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart.configure_mesh().x_desc("time (s)").y_desc(y_desc).draw().map_err(err)?;
    draw_lines(&mut chart, series.iter().map(|(name, f)| (*name, samples.iter().map(|s| (s.t_s, f(s))))))?;
    root.present().map_err(err)?;
    Ok(())
}

/// The colours of a plot's lines, in order.
const LINE_COLOURS: [RGBColor; 9] = [
    BLUE,
    RED,
    GREEN,
    MAGENTA,
    CYAN,
    BLACK,
    RGBColor(255, 140, 0),
    RGBColor(128, 0, 128),
    RGBColor(128, 128, 0),
];

/// Named lines on `chart`, coloured in turn, with their legend.
fn draw_lines<'a, 'b: 'a, 'n, L: IntoIterator<Item = (f64, f64)>>(
    chart: &mut ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    lines: impl IntoIterator<Item = (&'n str, L)>,
) -> Result<()> {
    for (i, (name, points)) in lines.into_iter().enumerate() {
        let c = LINE_COLOURS[i % LINE_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(points, c))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// A plot of several signals against time: file name, title, y axis, the signals.
type SeriesPlot = (&'static str, &'static str, &'static str, &'static [(&'static str, fn(&Sample) -> f64)]);

/// The time plots of a drop, besides the orbits.
const DROP_PLOTS: [SeriesPlot; 4] = [
    (
        "contact_force.png",
        "rotor/inner-race normal contact force",
        "force (N)",
        &[
            ("top radial", |s| s.normal_force_top_n),
            ("bottom radial", |s| s.normal_force_bottom_n),
            ("bottom axial", |s| s.axial_force_n),
        ],
    ),
    (
        "speeds.png",
        "rotor and inner-race speeds",
        "speed (rev/min)",
        &[
            ("rotor", |s| s.rotor_speed_rev_per_min),
            ("top inner race", |s| s.race_speed_top_rev_per_min),
            ("bottom inner race", |s| s.race_speed_bottom_rev_per_min),
        ],
    ),
    (
        "whirl.png",
        "rotor whirl rate at the bottom catcher bearing (negative = backward)",
        "whirl (rev/min)",
        &[("whirl rate", |s| s.whirl_bottom_rev_per_min)],
    ),
    (
        "temperatures.png",
        "bottom catcher-bearing node temperatures",
        "temperature (°C)",
        &[
            ("shaft T_s", |s| s.temperatures_c[1][0]),
            ("inner race T_i", |s| s.temperatures_c[1][1]),
            ("inner lubricant T_Li", |s| s.temperatures_c[1][2]),
            ("ball T_b", |s| s.temperatures_c[1][3]),
            ("outer lubricant T_Le", |s| s.temperatures_c[1][4]),
            ("outer race T_e", |s| s.temperatures_c[1][5]),
            ("journal T_j", |s| s.temperatures_c[1][6]),
            ("film T_sf", |s| s.temperatures_c[1][7]),
            ("housing T_h", |s| s.temperatures_c[1][8]),
        ],
    ),
];

/// The standard plot set of a drop.
pub fn plot_drop(dir: &Path, samples: &[Sample], clearance_um: f64, case: &str) -> Result<()> {
    plot_orbits(&dir.join("orbits.png"), samples, clearance_um, case)?;
    for (file, title, y_desc, series) in DROP_PLOTS {
        plot_series(&dir.join(file), samples, &format!("{case}: {title}"), y_desc, series)?;
    }
    Ok(())
}

/// Radial and axial pair stiffness against speed, one curve per preload, non-dimensionalised by
/// the zero-speed value of the lowest preload (as the paper's Fig. 9).
pub fn plot_bearing_stiffness(path: &Path, rows: &[BearingRow], preloads: &[f64]) -> Result<()> {
    register_fonts();
    let lowest = preloads.iter().cloned().fold(f64::INFINITY, f64::min);
    let base = rows
        .iter()
        .filter(|r| r.preload_n == lowest)
        .min_by(|a, b| a.speed_rev_per_min.total_cmp(&b.speed_rev_per_min))
        .ok_or(ReportError::Empty("no bearing rows to plot"))?;
    let (kr0, ka0) = (base.radial_stiffness_n_per_m, base.axial_stiffness_n_per_m);
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (left, right) = root.split_horizontally(600);
    let top = rows.iter().map(|r| r.speed_rev_per_min).fold(0.0, f64::max);
    for (area, name, radial) in [(left, "radial", true), (right, "axial", false)] {
        let val = |r: &BearingRow| {
            if radial {
                r.radial_stiffness_n_per_m / kr0
            } else {
                r.axial_stiffness_n_per_m / ka0
            }
        };
        let hi = rows.iter().map(val).fold(0.0, f64::max) * 1.1;
        let lo = rows.iter().map(val).fold(f64::INFINITY, f64::min) * 0.9;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("DB pair {name} stiffness / zero-speed {lowest} N value"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..top, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("inner-race speed (rev/min)")
            .y_desc("stiffness ratio")
            .draw()
            .map_err(err)?;
        let colours = [BLUE, RED, GREEN, MAGENTA, BLACK];
        for (i, &fa) in preloads.iter().enumerate() {
            let c = colours[i % colours.len()];
            chart
                .draw_series(LineSeries::new(
                    rows.iter().filter(|r| r.preload_n == fa).map(|r| (r.speed_rev_per_min, val(r))),
                    c.stroke_width(2),
                ))
                .map_err(err)?
                .label(format!("preload {fa} N"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One curve of [`plot_sfd_orbit`]: its label and (journal position [deg], radial force [N],
/// tangential force [N]) points.
pub type OrbitCurve = (String, Vec<(f64, f64, f64)>);

/// Radial and tangential film force against journal position on an offset orbit, one curve per
/// mesh (as the paper's Fig. 5).
pub fn plot_sfd_orbit(path: &Path, curves: &[OrbitCurve]) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (left, right) = root.split_horizontally(600);
    for (area, name, radial) in [(left, "tangential", false), (right, "radial", true)] {
        let pick = |p: &(f64, f64, f64)| if radial { p.1 } else { p.2 };
        let all: Vec<f64> = curves.iter().flat_map(|(_, pts)| pts.iter().map(pick)).collect();
        let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let pad = 0.1 * (hi - lo).abs().max(1.0);
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("{name} damper force"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..330.0, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart.configure_mesh().x_desc("journal position (deg)").y_desc("force (N)").draw().map_err(err)?;
        let colours = [BLACK, BLUE, RED];
        for (i, (label, pts)) in curves.iter().enumerate() {
            let c = colours[i % colours.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, pick(p))), c.stroke_width(2)))
                .map_err(err)?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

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
            return Err(ReportError::Empty("heat map: the values do not fill the grid"));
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

/// One panel of a stacked plot: its y-axis label and named (x, y) series.
pub struct Panel<'a> {
    pub y_desc: &'a str,
    pub series: Vec<(&'a str, Vec<(f64, f64)>)>,
}

/// Panels stacked over a shared x axis (`x_desc`), one PNG.
pub fn plot_panels(path: &Path, title: &str, x_desc: &str, panels: &[Panel<'_>]) -> Result<()> {
    register_fonts();
    let height = 60 + 260 * panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (1200, height)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let x_max = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|(_, v)| v.iter().map(|&(x, _)| x)))
        .fold(1e-9, f64::max);
    for (area, panel) in root.split_evenly((panels.len().max(1), 1)).iter().zip(panels) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, v) in &panel.series {
            for &(_, y) in v.iter().filter(|(_, y)| y.is_finite()) {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            (lo, hi) = (0.0, 1.0);
        }
        if hi - lo < 1e-9 * hi.abs().max(1.0) {
            (lo, hi) = (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0));
        }
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart.configure_mesh().x_desc(x_desc).y_desc(panel.y_desc).draw().map_err(err)?;
        draw_lines(&mut chart, panel.series.iter().map(|(name, v)| (*name, v.iter().copied())))?;
    }
    root.present().map_err(err)?;
    Ok(())
}
