//! PNG plots: a drop's orbits and time series, the bearing's stiffness, the damper's force on an
//! orbit, and stacked panels.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use super::{BearingRow, OutputError, Result};
use crate::sim::drop::Sample;

/// Registers the embedded font as `sans-serif`, once per process; every plot calls it first.
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure would only cost the plots their labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

pub(super) fn err<E: std::fmt::Debug>(e: E) -> OutputError {
    OutputError::Plot(format!("{e:?}"))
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
        .ok_or(OutputError::Empty("no bearing rows to plot"))?;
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
