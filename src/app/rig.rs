//! `flywheel-hil rig`: a scripted run of the virtual rig with the reference controller in-process,
//! and the drop's files every rig run writes after a bearing failure.

use std::path::Path;

use anyhow::{Context, Result};

use super::{positive, RigSource};
use crate::config;
use crate::output;
use crate::sim::drop::Sample;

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
    use crate::rig::faults::{admit_all, parse_fault};
    use crate::rig::{clock::RealClock, run_loop, LoopMode, Rig};
    positive("--duration", duration_s)?;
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
    admit_all(parsed.iter().map(|(f, _)| f), cfg.tick_rate_hz)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut rig = Rig::new(params, cfg.clone())?;
    rig.set_run_end(duration_s);
    let mut events = Vec::new();
    for (f, at) in parsed {
        rig.inject(f, at, &mut events)?;
    }
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let ticks = (duration_s * cfg.tick_rate_hz).round() as u64;
    let dec = cfg.ground_truth_decimation as u64;
    let mut truth = Vec::with_capacity((ticks / dec + 1) as usize);
    let clock = RealClock::new();
    let start = std::time::Instant::now();
    let run = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, ticks, |r| {
        if r.ticks() % dec == 0 {
            truth.push(r.ground_truth());
        }
    })
    .context("rig run")?;
    let wall = start.elapsed().as_secs_f64();
    output::write_csv(&out.join("ground_truth.csv"), &truth)?;
    events.extend(run.events);
    output::write_json(&out.join("events.json"), &events)?;
    let orbit = rig.levitated_max_orbit_m();
    let summary = RigSummary {
        levitated_max_orbit_um: [("top", orbit[0] * 1e6), ("bottom", orbit[1] * 1e6)].into_iter().collect(),
        first_contact_s: rig.first_contact_s(),
        bearing_failure_s: rig.bearing_failed_at_s(),
        ticks: run.report.status.ticks,
        tick_rate_hz: cfg.tick_rate_hz,
        tet_p50_us: run.report.tet_percentile_us(0.5),
        tet_p99_us: run.report.tet_percentile_us(0.99),
        tet_max_us: run.report.tet_percentile_us(1.0),
        rejected_commands: rig.rejected_commands(),
        simulated_time_s: rig.time_s(),
        wall_time_s: wall,
    };
    output::write_json(&out.join("rig.json"), &summary)?;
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
    let doc = output::PisDocument {
        case: "rig",
        pis: &pis,
        simulated_time_s: rig.time_s() - tf,
        wall_time_s,
        extras: &extras,
    };
    output::write_json(&out.join("pis.json"), &doc)?;
    let samples: Vec<Sample> = truth.iter().filter(|g| g.sample.t_s >= tf).map(|g| g.sample).collect();
    output::plot_drop(out, &samples, rig.model.p.catcher.radial_clearance_m * 1e6, title)?;
    Ok(())
}
