//! `flywheel-hil whirl-map`: the drop over a grid of rotor/inner-race friction and damper-oil
//! viscosity, to show where the rotor goes into the high-speed backward whirl. Every cell is a
//! full drop of the base case with μd, μs = μd + `static_excess` and the damper viscosity of the
//! cell; the grid runs in parallel. Writes `whirl-map.json` (every cell's numbers) and
//! `whirl-map.png` (peak contact force and peak backward whirl rate, Table 4's cases marked).

use std::path::Path;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use super::{positive, RigSource};
use crate::config;
use crate::output;
use crate::sim::drop::DropSim;

/// A closed range `start:stop:count` of evenly spaced values (both ends included).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axis {
    pub start: f64,
    pub stop: f64,
    pub count: usize,
}

impl Axis {
    /// Parses `start:stop:count` for option `name`: positive finite ends, start ≤ stop,
    /// count ≥ 2 (or 1 with start = stop).
    pub fn parse(name: &str, text: &str) -> Result<Self> {
        let parts: Vec<&str> = text.split(':').map(str::trim).collect();
        let [a, b, n] = parts[..] else {
            bail!("{name} `{text}`: expected start:stop:count, e.g. 0.05:0.5:10");
        };
        let num = |s: &str| -> Result<f64> {
            let v: f64 = s.parse().with_context(|| format!("{name} `{text}`: `{s}` is not a number"))?;
            if !(v.is_finite() && v > 0.0) {
                bail!("{name} `{text}`: `{s}` must be a positive number");
            }
            Ok(v)
        };
        let (start, stop) = (num(a)?, num(b)?);
        let count: usize =
            n.parse().with_context(|| format!("{name} `{text}`: count `{n}` is not a whole number"))?;
        if start > stop {
            bail!("{name} `{text}`: start {start} is above stop {stop}");
        }
        if count == 0 || count > 200 || (count == 1 && start != stop) {
            bail!("{name} `{text}`: count must be 2..=200 (1 only when start = stop)");
        }
        Ok(Self { start, stop, count })
    }

    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.start];
        }
        let step = (self.stop - self.start) / (self.count - 1) as f64;
        (0..self.count).map(|k| self.start + step * k as f64).collect()
    }
}

/// What `whirl-map` runs.
#[derive(Debug, Clone)]
pub struct WhirlMapArgs<'a> {
    /// Dynamic friction coefficient μd.
    pub mu: Axis,
    /// Damper-oil viscosity at 40 °C [cP].
    pub viscosity_cp: Axis,
    /// The Table 4 case whose preload and side load the map keeps.
    pub base_case: &'a str,
    /// μs − μd (Table 4's pairs are all 0.2 apart).
    pub static_excess: f64,
    pub duration_s: Option<f64>,
    pub jobs: Option<usize>,
    pub out: &'a Path,
}

/// One cell of the map.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Cell {
    pub mu_dynamic: f64,
    pub mu_static: f64,
    pub viscosity_cp: f64,
    /// PI 1 [N].
    pub peak_normal_force_n: f64,
    /// Most backward instantaneous whirl in contact [rev/min].
    pub peak_backward_whirl_rev_per_min: f64,
    /// PI 4 [rev/min].
    pub final_whirl_rev_per_min: f64,
    /// PI 3 [mm].
    pub min_mb_air_gap_mm: f64,
    /// Largest damper eccentricity ratio of the two catcher bearings.
    pub max_eccentricity_ratio: f64,
    /// The damper passed the film cut-off (the paper's sign of the whirl, Section 3).
    pub film_cut_off: bool,
    pub wall_time_s: f64,
}

/// A Table 4 case on the map (same preload and side load as the base case).
#[derive(Debug, Clone, Serialize)]
pub struct Marker {
    pub case: String,
    pub mu_dynamic: f64,
    pub viscosity_cp: f64,
}

/// The map as written to `whirl-map.json`.
#[derive(Debug, Clone, Serialize)]
pub struct WhirlMap {
    pub base_case: String,
    pub preload_n: f64,
    pub side_load_n: f64,
    pub static_excess: f64,
    pub duration_s: f64,
    pub cutoff_eccentricity: f64,
    pub mu_dynamic: Vec<f64>,
    pub viscosity_cp: Vec<f64>,
    /// Row-major: `cells[i_mu * viscosity_cp.len() + i_visc]`.
    pub cells: Vec<Cell>,
    pub table4_on_map: Vec<Marker>,
    /// Table 4 cases with another preload or side load (not on this map).
    pub table4_off_map: Vec<String>,
}

/// Runs the grid; returns the map (also written to `out`).
pub fn whirl_map_job(src: &RigSource, a: &WhirlMapArgs) -> Result<WhirlMap> {
    let params = src.load()?;
    let mut base = config::with_case(&params, a.base_case, &src.set)?;
    if !(a.static_excess.is_finite() && a.static_excess >= 0.0) {
        bail!("--static-excess {}: must be a number >= 0", a.static_excess);
    }
    if let Some(d) = a.duration_s {
        base.scenario.duration_s = positive("--duration", d)?;
    }
    let (mus, viscs) = (a.mu.values(), a.viscosity_cp.values());
    let grid: Vec<(f64, f64)> = mus.iter().flat_map(|&m| viscs.iter().map(move |&v| (m, v))).collect();
    // Each cell checked before any runs: a bad corner fails at once, not after the rest.
    let cells_params = grid
        .iter()
        .map(|&(mu, cp)| {
            let mut p = base.clone();
            p.contact.mu_dynamic = mu;
            p.contact.mu_static = mu + a.static_excess;
            p.sfd.viscosity_pa_s = cp * 1e-3;
            p.validate().with_context(|| format!("cell μd = {mu}, {cp} cP"))?;
            Ok(p)
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.jobs.unwrap_or(0)).build()?;
    let bar = ProgressBar::new(grid.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} cells  {elapsed_precise}")?);
    let cutoff = base.sfd.cutoff_eccentricity;
    let cells: Vec<Cell> = pool.install(|| {
        cells_params
            .into_par_iter()
            .map(|p| {
                let (mu, ms, cp) = (p.contact.mu_dynamic, p.contact.mu_static, p.sfd.viscosity_pa_s * 1e3);
                let start = std::time::Instant::now();
                let r = DropSim::new(p.drop_params())
                    .with_context(|| format!("building the rig for μd = {mu}, {cp} cP"))?
                    .run_pis()
                    .with_context(|| format!("drop at μd = {mu}, {cp} cP"))?;
                bar.inc(1);
                let ecc = r.extras.max_eccentricity_ratio[0].max(r.extras.max_eccentricity_ratio[1]);
                Ok(Cell {
                    mu_dynamic: mu,
                    mu_static: ms,
                    viscosity_cp: cp,
                    peak_normal_force_n: r.pis.peak_normal_force_n,
                    peak_backward_whirl_rev_per_min: r.extras.peak_backward_whirl_rev_per_min,
                    final_whirl_rev_per_min: r.pis.final_whirl_rev_per_min,
                    min_mb_air_gap_mm: r.pis.min_mb_air_gap_mm,
                    max_eccentricity_ratio: ecc,
                    film_cut_off: ecc > cutoff,
                    wall_time_s: start.elapsed().as_secs_f64(),
                })
            })
            .collect::<Result<Vec<_>>>()
    })?;
    bar.finish_and_clear();
    let (mut on, mut off) = (Vec::new(), Vec::new());
    for (name, c) in &params.cases {
        if c.preload_n == base.bearing.preload_n && c.side_load_n == base.scenario.side_load_n {
            on.push(Marker {
                case: name.clone(),
                mu_dynamic: c.mu_dynamic,
                viscosity_cp: c.viscosity_cp_at_40c,
            });
        } else {
            off.push(name.clone());
        }
    }
    let map = WhirlMap {
        base_case: a.base_case.to_string(),
        preload_n: base.bearing.preload_n,
        side_load_n: base.scenario.side_load_n,
        static_excess: a.static_excess,
        duration_s: base.scenario.duration_s,
        cutoff_eccentricity: cutoff,
        mu_dynamic: mus,
        viscosity_cp: viscs,
        cells,
        table4_on_map: on,
        table4_off_map: off,
    };
    output::write_json(&a.out.join("whirl-map.json"), &map)?;
    plot(&a.out.join("whirl-map.png"), &map)?;
    let worst = map.cells.iter().max_by(|x, y| x.peak_normal_force_n.total_cmp(&y.peak_normal_force_n));
    if let Some(w) = worst {
        out!(
            "whirl map of {} ({} cells): peak contact force {:.0}–{:.0} N, the largest at μd = {:.3}, {:.1} cP \
(peak backward whirl {:.0} rev/min); {} cells past the film cut-off ε > {}; {}",
            map.base_case,
            map.cells.len(),
            map.cells.iter().map(|c| c.peak_normal_force_n).fold(f64::INFINITY, f64::min),
            w.peak_normal_force_n,
            w.mu_dynamic,
            w.viscosity_cp,
            w.peak_backward_whirl_rev_per_min,
            map.cells.iter().filter(|c| c.film_cut_off).count(),
            cutoff,
            a.out.join("whirl-map.png").display()
        );
    }
    Ok(map)
}

/// Peak contact force (log colour) and peak backward whirl, μd up, viscosity across; cells
/// past the film cut-off outlined, the Table 4 cases on the map marked.
fn plot(path: &Path, map: &WhirlMap) -> Result<()> {
    // Cells are stored by μd then viscosity: μd is the plot's y, viscosity its x.
    // Cases at the same point share one marker ("I-3 = III-3"); those off the grid are left out.
    let inside = |v: f64, g: &[f64]| {
        let pad = if g.len() > 1 { 0.5 * (g[1] - g[0]) } else { 0.05 * g[0] };
        v >= g[0] - pad && v <= g[g.len() - 1] + pad
    };
    let mut markers: Vec<(String, f64, f64)> = Vec::new();
    for m in &map.table4_on_map {
        if !(inside(m.viscosity_cp, &map.viscosity_cp) && inside(m.mu_dynamic, &map.mu_dynamic)) {
            continue;
        }
        match markers.iter_mut().find(|(_, x, y)| *x == m.viscosity_cp && *y == m.mu_dynamic) {
            Some(existing) => existing.0 = format!("{} = {}", existing.0, m.case),
            None => markers.push((m.case.clone(), m.viscosity_cp, m.mu_dynamic)),
        }
    }
    let outlined: Vec<bool> = map.cells.iter().map(|c| c.film_cut_off).collect();
    let titles = [
        format!(
            "{}: peak contact force (N); red: damper past ε = {}",
            map.base_case, map.cutoff_eccentricity
        ),
        format!("{}: peak backward whirl in contact (rev/min)", map.base_case),
    ];
    let y_label = format!("dynamic friction μd (μs = μd + {})", map.static_excess);
    let values = [
        map.cells.iter().map(|c| c.peak_normal_force_n).collect::<Vec<_>>(),
        map.cells.iter().map(|c| c.peak_backward_whirl_rev_per_min).collect::<Vec<_>>(),
    ];
    let panels: Vec<output::HeatMap> = titles
        .iter()
        .zip(values)
        .enumerate()
        .map(|(k, (title, values))| output::HeatMap {
            title,
            x_label: "damper oil viscosity at 40 °C (cP)",
            y_label: &y_label,
            xs: &map.viscosity_cp,
            ys: &map.mu_dynamic,
            values,
            log_colour: k == 0,
            outlined: outlined.clone(),
            markers: &markers,
        })
        .collect();
    Ok(output::plot_heat_maps(path, &panels)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_and_reject_what_they_cannot_run() {
        let a = Axis::parse("--mu", "0.05:0.5:10").unwrap();
        let v = a.values();
        assert_eq!(v.len(), 10);
        assert_eq!(v[0], 0.05);
        assert!((v[9] - 0.5).abs() < 1e-12);
        assert!((v[1] - 0.1).abs() < 1e-12);
        assert_eq!(Axis::parse("--mu", "0.2:0.2:1").unwrap().values(), vec![0.2]);
        for bad in ["0.5:0.05:10", "0.05:0.5", "0:0.5:3", "a:0.5:3", "0.1:0.5:0", "0.1:0.5:1", "0.1:0.5:2.5"]
        {
            let e = Axis::parse("--mu", bad).unwrap_err().to_string();
            assert!(e.contains("--mu") && e.contains(bad), "{bad}: {e}");
        }
    }
}
