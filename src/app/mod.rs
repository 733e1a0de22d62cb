//! The command-line jobs. This is the only layer that reads the wall clock, shows progress and
//! writes files.

/// Prints to standard output; a closed pipe (`flywheel-hil … | head`) ends the output quietly
/// instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

pub mod fleet;
pub mod net;
pub mod soak;
pub mod whirl_map;

use crate::config;
use crate::report::{self, BearingRow};
use crate::rig_params::RigParams;
use crate::sim::drop::{DropResult, DropSim, Sample};
use crate::sim::pis::PerformanceIndices;

/// The exit of a command-line program: the whole error chain on one line, no backtrace (errors
/// at this level are about the user's input), and a failure status.
pub fn exit(result: Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Options shared by the jobs that load the rig.
#[derive(Debug, Clone, Default)]
pub struct RigSource {
    pub config: Option<PathBuf>,
    pub set: Vec<String>,
}

impl RigSource {
    pub fn load(&self) -> Result<RigParams> {
        Ok(config::load(self.config.as_deref(), &self.set)?)
    }
}

/// Runs one case to the end; returns the result, the samples and the wall time.
pub fn run_case(
    params: &RigParams,
    overrides: &[String],
    case: &str,
    duration_s: Option<f64>,
    keep_samples: bool,
) -> Result<(DropResult, Vec<Sample>, f64)> {
    let mut p = config::with_case(params, case, overrides)?;
    if let Some(d) = duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be a positive number of seconds");
        }
        p.scenario.duration_s = d;
    }
    let interval = p.scenario.output_interval_s;
    let mut sim =
        DropSim::new(p.drop_params()).with_context(|| format!("building the rig for case {case}"))?;
    let mut samples = Vec::new();
    let start = Instant::now();
    let result = if keep_samples { sim.run(interval, |s| samples.push(*s)) } else { sim.run_pis() }
        .with_context(|| format!("case {case}"))?;
    Ok((result, samples, start.elapsed().as_secs_f64()))
}

/// `flywheel-hil drop`.
pub fn drop_job(src: &RigSource, case: &str, out: &Path, duration_s: Option<f64>) -> Result<()> {
    let params = src.load()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (result, samples, wall) = run_case(&params, &src.set, case, duration_s, true)?;
    let doc = report::PisDocument {
        case,
        pis: &result.pis,
        simulated_time_s: result.simulated_time_s,
        wall_time_s: wall,
        extras: &result.extras,
    };
    report::write_json(&out.join("pis.json"), &doc)?;
    report::write_csv(&out.join("timeseries.csv"), &samples)?;
    report::plot_drop(out, &samples, params.catcher.radial_clearance_m * 1e6, case)?;
    let s = result.stats;
    tracing::info!(
        case,
        wall_time_s = wall,
        real_time_factor = result.simulated_time_s / wall,
        steps = s.accepted_steps,
        rejected = s.rejected_steps,
        events = s.events,
        rhs = s.rhs_evaluations,
        "drop finished"
    );
    out!("{}", serde_json::to_string_pretty(&result.pis)?);
    out!(
        "case {case}: {:.3} s simulated in {:.2} s wall (real-time factor {:.2}); {} steps, {} rejected, {} events; output in {}",
        result.simulated_time_s,
        wall,
        result.simulated_time_s / wall,
        s.accepted_steps,
        s.rejected_steps,
        s.events,
        out.display()
    );
    Ok(())
}

/// Expands a case selection: `all`, a group (`I`, `II`, `III`, `IV`) or a comma list.
pub fn select_cases(params: &RigParams, spec: &str) -> Result<Vec<String>> {
    let mut names: Vec<String> =
        params.cases.iter().filter(|(_, c)| c.in_sweep).map(|(n, _)| n.clone()).collect();
    // Paper order: group, then number.
    names.sort_by_key(|n| {
        let (g, k) = n.split_once('-').unwrap_or((n.as_str(), "0"));
        let gi = ["I", "II", "III", "IV"].iter().position(|x| *x == g).unwrap_or(99);
        let digits: String = k.chars().take_while(char::is_ascii_digit).collect();
        (gi, digits.parse::<u32>().unwrap_or(0), k.to_string())
    });
    let spec = spec.trim();
    if spec == "all" {
        return Ok(names);
    }
    if ["I", "II", "III", "IV"].contains(&spec) {
        return Ok(names.into_iter().filter(|n| n.split('-').next() == Some(spec)).collect());
    }
    let mut out = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if !params.cases.contains_key(part) {
            let known: Vec<&str> = params.cases.keys().map(String::as_str).collect();
            bail!("--cases: unknown case `{part}`; known: {}", known.join(", "));
        }
        out.push(part.to_string());
    }
    if out.is_empty() {
        bail!("--cases: no case selected by `{spec}`");
    }
    Ok(out)
}

/// `flywheel-hil sweep`.
pub fn sweep_job(
    src: &RigSource,
    cases: &str,
    out: &Path,
    jobs: Option<usize>,
    duration_s: Option<f64>,
) -> Result<()> {
    let params = src.load()?;
    let names = select_cases(&params, cases)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.unwrap_or(0)).build()?;
    let bar = ProgressBar::new(names.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} cases  {elapsed_precise}  {msg}")?);
    let results: Vec<Result<(String, DropResult, f64)>> = pool.install(|| {
        names
            .par_iter()
            .map(|name| {
                let r = run_case(&params, &src.set, name, duration_s, false)
                    .map(|(r, _, w)| (name.clone(), r, w));
                bar.inc(1);
                bar.set_message(name.clone());
                r
            })
            .collect()
    });
    bar.finish();
    let mut table = Vec::new();
    let mut json = serde_json::Map::new();
    for r in results {
        let (name, res, wall) = r?;
        json.insert(
            name.clone(),
            serde_json::json!({
                "pis": res.pis,
                "extras": res.extras,
                "simulated_time_s": res.simulated_time_s,
                "wall_time_s": wall,
            }),
        );
        table.push((name, res.pis));
    }
    report::write_json(&out.join("summary.json"), &serde_json::json!({ "cases": json }))?;
    let md = report::pi_table_markdown(&table);
    std::fs::write(out.join("summary.md"), &md)?;
    out!("{md}");
    Ok(())
}

/// The PIs of one case without writing anything (tests and benches use it).
pub fn case_pis(params: &RigParams, case: &str, duration_s: Option<f64>) -> Result<PerformanceIndices> {
    Ok(run_case(params, &[], case, duration_s, false)?.0.pis)
}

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
        report::plot_bearing_stiffness(path, &curves, &preloads)?;
    }
    Ok(())
}

/// The film force for one journal position on a circular whirl orbit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SfdPoint {
    pub radial_force_n: f64,
    pub tangential_force_n: f64,
    pub power_loss_w: f64,
    pub cavitated_fraction: f64,
}

/// Parses `32x10`.
pub fn parse_mesh(text: &str) -> Result<crate::model::sfd_fe::Mesh> {
    let (a, b) =
        text.split_once('x').with_context(|| format!("--mesh {text}: expected CIRCxAXIAL, e.g. 32x10"))?;
    let n_circ: usize = a.trim().parse().with_context(|| format!("--mesh {text}: `{a}` is not a count"))?;
    let n_axial: usize = b.trim().parse().with_context(|| format!("--mesh {text}: `{b}` is not a count"))?;
    Ok(crate::model::sfd_fe::Mesh { n_circ, n_axial })
}

/// Film force on a circular whirl orbit of eccentricity ratio `eps` about (offset, 0), at orbit
/// angle `angle_rad`: radial along the eccentricity (damper centre → journal centre, positive
/// outward), tangential along the whirl (positive with it).
pub fn sfd_point(
    params: &RigParams,
    mesh: crate::model::sfd_fe::Mesh,
    viscosity_pa_s: f64,
    eps: f64,
    whirl_rad_s: f64,
    offset_m: f64,
    angle_rad: f64,
) -> Result<SfdPoint> {
    use crate::model::sfd_fe::FeSfd;
    let sf = &params.sfd;
    let mut fe = FeSfd::new(sf.geometry(), mesh, 0.0)?;
    let r = eps * sf.clearance_m;
    let (s, c) = angle_rad.sin_cos();
    let (x, y) = (offset_m + r * c, r * s);
    let (vx, vy) = (-r * whirl_rad_s * s, r * whirl_rad_s * c);
    if x.hypot(y) >= sf.clearance_m {
        bail!(
            "journal at {:.1} µm from the centre is outside the {:.1} µm clearance",
            x.hypot(y) * 1e6,
            sf.clearance_m * 1e6
        );
    }
    let f = fe.force_fresh(x, y, vx, vy, viscosity_pa_s);
    // Resolve along the journal's eccentricity from the damper centre and the whirl direction.
    let e = x.hypot(y).max(1e-300);
    let (ex, ey) = if x.hypot(y) > 0.0 { (x / e, y / e) } else { (c, s) };
    let sign = whirl_rad_s.signum();
    Ok(SfdPoint {
        radial_force_n: f.fx_n * ex + f.fy_n * ey,
        tangential_force_n: sign * (f.fy_n * ex - f.fx_n * ey),
        power_loss_w: f.power_loss_w,
        cavitated_fraction: f.cavitated_fraction,
    })
}

/// `flywheel-hil sfd`.
#[allow(clippy::too_many_arguments)]
pub fn sfd_job(
    src: &RigSource,
    viscosity_cp: f64,
    eps: f64,
    whirl_hz: f64,
    mesh: &str,
    offset_x_mm: f64,
    json: bool,
    plot: Option<&Path>,
) -> Result<()> {
    let params = src.load()?;
    if !(viscosity_cp.is_finite() && viscosity_cp > 0.0) {
        bail!("--viscosity-cp {viscosity_cp}: must be > 0");
    }
    if !(eps.is_finite() && (0.0..1.0).contains(&eps)) {
        bail!("--eccentricity {eps}: must be in [0, 1)");
    }
    if !whirl_hz.is_finite() || whirl_hz == 0.0 {
        bail!("--whirl-hz {whirl_hz}: must be a non-zero number");
    }
    if !offset_x_mm.is_finite() {
        bail!("--offset-x-mm {offset_x_mm}: must be a number");
    }
    let mesh = parse_mesh(mesh)?;
    let mu = viscosity_cp * 1e-3;
    let w = whirl_hz * std::f64::consts::TAU;
    let offset = offset_x_mm * 1e-3;
    let p = sfd_point(&params, mesh, mu, eps, w, offset, 0.0)?;
    if json {
        out!("{}", serde_json::to_string_pretty(&p)?);
    } else {
        out!(
            "radial {:.3} N, tangential {:.3} N, power loss {:.3} W, cavitated {:.1}%",
            p.radial_force_n,
            p.tangential_force_n,
            p.power_loss_w,
            100.0 * p.cavitated_fraction
        );
    }
    if let Some(path) = plot {
        let meshes = [(32, 10), (64, 20), (128, 40)];
        let mut curves = Vec::new();
        for (nc, na) in meshes {
            let m = crate::model::sfd_fe::Mesh { n_circ: nc, n_axial: na };
            let mut pts = Vec::new();
            for k in 0..12 {
                let a = (30.0 * k as f64).to_radians();
                let q = sfd_point(&params, m, mu, eps, w, offset, a)?;
                pts.push((30.0 * k as f64, q.radial_force_n, q.tangential_force_n));
            }
            curves.push((format!("{nc}x{na}"), pts));
        }
        report::plot_sfd_orbit(path, &curves)?;
    }
    Ok(())
}

/// `rig.json`: what a scripted rig run did.
#[derive(Debug, serde::Serialize)]
pub struct RigSummary {
    pub levitated_max_orbit_um: std::collections::BTreeMap<&'static str, f64>,
    pub first_contact_s: Option<f64>,
    pub bearing_failure_s: Option<f64>,
    pub ticks: u64,
    pub tick_rate_hz: f64,
    pub tet_p50_us: f64,
    pub tet_p99_us: f64,
    pub tet_max_us: f64,
    pub rejected_commands: u64,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
}

/// `flywheel-hil rig`: a scripted run in `free` mode with the reference controller in-process.
pub fn rig_job(
    src: &RigSource,
    duration_s: f64,
    fail_at_s: Option<f64>,
    fault_specs: &[String],
    rate_hz: Option<f64>,
    seed: Option<u64>,
    out: &Path,
) -> Result<()> {
    use crate::rig::controller::ReferenceController;
    use crate::rig::{clock::RealClock, faults::parse_fault, run_loop, LoopMode, Rig};
    if !(duration_s.is_finite() && duration_s > 0.0) {
        bail!("--duration {duration_s}: must be a positive number of seconds");
    }
    let mut set = src.set.clone();
    if let Some(r) = rate_hz {
        set.push(format!("rig.tick_rate_hz={r}"));
    }
    if let Some(s) = seed {
        set.push(format!("rig.seed={s}"));
    }
    let (params, cfg) = config::load_rig(src.config.as_deref(), &set)?;
    let params = config::with_case(&params, "I-3", &set)?;
    let mut faults = Vec::new();
    if let Some(t) = fail_at_s {
        faults.push(format!("mb:all:power_loss@{t}"));
    }
    faults.extend(fault_specs.iter().cloned());
    let parsed = faults.iter().map(|f| parse_fault(f)).collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut rig = Rig::new(params, cfg.clone())?;
    rig.set_run_end(duration_s);
    for (f, at) in parsed {
        rig.inject(f, at);
    }
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let ticks = (duration_s * cfg.tick_rate_hz).round() as u64;
    let dec = cfg.ground_truth_decimation as u64;
    let mut truth = Vec::with_capacity((ticks / dec + 1) as usize);
    let clock = RealClock::new();
    let start = std::time::Instant::now();
    let stats = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, ticks, |r| {
        if r.ticks() % dec == 0 {
            truth.push(r.ground_truth());
        }
    })
    .context("rig run")?;
    let wall = start.elapsed().as_secs_f64();
    report::write_csv(&out.join("ground_truth.csv"), &truth)?;
    report::write_json(&out.join("events.json"), &rig.events)?;
    let orbit = rig.levitated_max_orbit_m();
    let summary = RigSummary {
        levitated_max_orbit_um: [("top", orbit[0] * 1e6), ("bottom", orbit[1] * 1e6)].into_iter().collect(),
        first_contact_s: rig.first_contact_s(),
        bearing_failure_s: rig.bearing_failed_at_s(),
        ticks: stats.ticks,
        tick_rate_hz: cfg.tick_rate_hz,
        tet_p50_us: stats.tet_percentile_us(0.5),
        tet_p99_us: stats.tet_percentile_us(0.99),
        tet_max_us: stats.tet_percentile_us(1.0),
        rejected_commands: rig.rejected_commands(),
        simulated_time_s: rig.time_s(),
        wall_time_s: wall,
    };
    report::write_json(&out.join("rig.json"), &summary)?;
    write_drop_outputs(&rig, &truth, out, wall, "rig drop")?;
    out!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

/// After a bearing failure: the drop's PIs (`pis.json`) and plots from the truth since the
/// failure.
pub fn write_drop_outputs(
    rig: &crate::rig::Rig,
    truth: &[crate::rig::GroundTruth],
    out: &Path,
    wall_time_s: f64,
    title: &str,
) -> Result<()> {
    let (Some(tf), Some(tracker)) = (rig.bearing_failed_at_s(), rig.drop_tracker.as_ref()) else {
        return Ok(());
    };
    let (pis, extras) = tracker.finish();
    let doc = report::PisDocument {
        case: "rig",
        pis: &pis,
        simulated_time_s: rig.time_s() - tf,
        wall_time_s,
        extras: &extras,
    };
    report::write_json(&out.join("pis.json"), &doc)?;
    let samples: Vec<Sample> = truth.iter().filter(|g| g.sample.t_s >= tf).map(|g| g.sample).collect();
    report::plot_drop(out, &samples, rig.model.p.catcher.radial_clearance_m * 1e6, title)?;
    Ok(())
}
