//! The linear model's pictures: the Campbell diagram (modes over speed, open loop and closed by
//! the reference controller) and the sensitivity function's magnitude with ISO 14839-3's zones.

use std::path::Path;

use plotters::prelude::*;

use super::plot::{err, register_fonts};
use super::Result;
use crate::linear::{CampbellColumn, Whirl};

fn whirl_style(w: Whirl) -> (RGBColor, &'static str) {
    let color = match w {
        Whirl::Forward => RGBColor(200, 30, 30),
        Whirl::Backward => RGBColor(30, 60, 200),
        Whirl::Standing => RGBColor(120, 120, 120),
        Whirl::Axial => RGBColor(20, 150, 60),
        Whirl::Real => RGBColor(0, 0, 0),
    };
    (color, w.name())
}

/// The Campbell diagram: each mode's frequency against speed, coloured by its whirl, with the
/// once-per-revolution line; left the plant alone, right the loop closed by the reference
/// controller (d ticks of delay), up to `max_hz`.
pub fn plot_campbell(path: &Path, columns: &[CampbellColumn], max_hz: f64, delay_ticks: u32) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1400, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let speed_max = columns.iter().map(|c| c.speed_rev_per_min).fold(1.0, f64::max);
    let (left, right) = root.split_horizontally(700);
    let closed_title = format!("closed by the reference controller (d = {delay_ticks})");
    for (area, closed, title) in
        [(left, false, "the plant (open loop)"), (right, true, closed_title.as_str())]
    {
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("Campbell diagram: {title}"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..speed_max, 0.0..max_hz)
            .map_err(err)?;
        chart.configure_mesh().x_desc("speed (rev/min)").y_desc("frequency (Hz)").draw().map_err(err)?;
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (speed_max, speed_max / 60.0)], BLACK.stroke_width(1)))
            .map_err(err)?
            .label("1× (synchronous)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        for w in [Whirl::Forward, Whirl::Backward, Whirl::Standing, Whirl::Axial] {
            let (color, name) = whirl_style(w);
            let points: Vec<(f64, f64)> = columns
                .iter()
                .flat_map(|c| {
                    let modes = if closed { &c.closed_loop } else { &c.open_loop };
                    modes
                        .iter()
                        .filter(move |m| m.whirl == w && m.frequency_hz > 0.0 && m.frequency_hz <= max_hz)
                        .map(move |m| (c.speed_rev_per_min, m.frequency_hz))
                })
                .collect();
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One axis of a sensitivity plot: the measured points (Hz, dB) and, when known, the prediction.
pub struct SensitivityCurve<'a> {
    pub axis: &'a str,
    pub measured: Vec<(f64, f64)>,
    pub predicted: Vec<(f64, f64)>,
}

/// ISO 14839-3's zone limits on the sensitivity peak [dB]: A/B, B/C, C/D.
pub const ZONE_LIMITS_DB: [(f64, &str); 3] = [(9.5, "A/B 9.5 dB"), (12.0, "B/C 12 dB"), (14.0, "C/D 14 dB")];

/// The sensitivity function's magnitude per axis over log frequency, with the zone limits.
pub fn plot_sensitivity(path: &Path, title: &str, curves: &[SensitivityCurve<'_>]) -> Result<()> {
    register_fonts();
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let all = curves.iter().flat_map(|c| c.measured.iter().chain(&c.predicted));
    let (mut f_lo, mut f_hi, mut db_lo, mut db_hi) = (f64::INFINITY, 0.0_f64, -10.0_f64, 16.0_f64);
    for &(f, db) in all.filter(|(f, db)| *f > 0.0 && db.is_finite()) {
        f_lo = f_lo.min(f);
        f_hi = f_hi.max(f);
        db_lo = db_lo.min(db - 1.0);
        db_hi = db_hi.max(db + 1.0);
    }
    if !f_lo.is_finite() {
        (f_lo, f_hi) = (1.0, 10.0);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), db_lo..db_hi)
        .map_err(err)?;
    chart.configure_mesh().x_desc("frequency (Hz)").y_desc("|S| (dB)").draw().map_err(err)?;
    for (limit, name) in ZONE_LIMITS_DB {
        chart
            .draw_series(LineSeries::new([(f_lo, limit), (f_hi, limit)], BLACK.mix(0.5).stroke_width(1)))
            .map_err(err)?;
        chart
            .draw_series([Text::new(name.to_string(), (f_lo * 1.05, limit + 0.2), ("sans-serif", 13))])
            .map_err(err)?;
    }
    for (i, c) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if !c.predicted.is_empty() {
            chart
                .draw_series(LineSeries::new(c.predicted.iter().copied(), color.stroke_width(1)))
                .map_err(err)?;
        }
        chart
            .draw_series(c.measured.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(err)?
            .label(c.axis.to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
