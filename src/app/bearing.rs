//! `flywheel-hil bearing`: the catcher bearings' DB pair stiffness at each preload and speed.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::RigSource;
use crate::output::{self, BearingRow};
use crate::rig_params::RigParams;

/// Parses a comma list of numbers for option `name`.
pub fn parse_list(name: &str, text: &str) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let v: f64 = part.parse().with_context(|| format!("{name}: `{part}` is not a number"))?;
        if !v.is_finite() || v < 0.0 {
            bail!("{name}: `{part}` must be a finite number >= 0");
        }
        out.push(v);
    }
    if out.is_empty() {
        bail!("{name}: give at least one value");
    }
    Ok(out)
}

/// Direct solves of the installed DB pair (no table) at each preload and speed.
pub fn bearing_rows(params: &RigParams, preloads_n: &[f64], speeds_rpm: &[f64]) -> Result<Vec<BearingRow>> {
    use crate::model::ball_bearing::{rpm_to_rad_s, DuplexPair, PreloadMode};
    let pair = DuplexPair::new(&params.bearing.geometry)?;
    let mut rows = Vec::new();
    for &fa in preloads_n {
        for &n in speeds_rpm {
            let s = pair.solve_preloaded(fa, rpm_to_rad_s(n), PreloadMode::ConstantForce)?;
            rows.push(BearingRow {
                preload_n: fa,
                speed_rev_per_min: n,
                radial_stiffness_n_per_m: s.stiffness.radial_n_per_m,
                axial_stiffness_n_per_m: s.stiffness.axial_n_per_m,
                contact_angle_inner_deg: s.stiffness.contact_angle_inner_deg,
                contact_angle_outer_deg: s.stiffness.contact_angle_outer_deg,
            });
        }
    }
    Ok(rows)
}

/// `flywheel-hil bearing`.
pub fn bearing_job(
    src: &RigSource,
    preloads: &str,
    speeds: &str,
    json: bool,
    plot: Option<&Path>,
) -> Result<()> {
    let params = src.load()?;
    let preloads = parse_list("--preload", preloads)?;
    let speeds = parse_list("--speed", speeds)?;
    let rows = bearing_rows(&params, &preloads, &speeds)?;
    if json {
        out!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        out!(
            "{:>10} {:>10} {:>14} {:>14} {:>10} {:>10}",
            "preload_N",
            "rev/min",
            "K_radial_N/m",
            "K_axial_N/m",
            "a_in_deg",
            "a_out_deg"
        );
        for r in &rows {
            out!(
                "{:>10.2} {:>10.0} {:>14.4e} {:>14.4e} {:>10.3} {:>10.3}",
                r.preload_n,
                r.speed_rev_per_min,
                r.radial_stiffness_n_per_m,
                r.axial_stiffness_n_per_m,
                r.contact_angle_inner_deg,
                r.contact_angle_outer_deg
            );
        }
    }
    if let Some(path) = plot {
        // A smooth curve per preload over the requested speed range, like the paper's Fig. 9.
        let top = speeds.iter().cloned().fold(0.0, f64::max).max(1000.0);
        let grid: Vec<f64> = (0..=40).map(|i| top * i as f64 / 40.0).collect();
        let curves = bearing_rows(&params, &preloads, &grid)?;
        output::plot_bearing_stiffness(path, &curves, &preloads)?;
    }
    Ok(())
}
