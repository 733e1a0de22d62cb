//! `flywheel-hil drop` and `sweep`: one Table 4 case, or a selection of them in parallel.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::{positive, RigSource};
use crate::config;
use crate::output;
use crate::rig_params::RigParams;
use crate::sim::drop::{DropResult, DropSim, Sample};
use crate::sim::pis::PerformanceIndices;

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
        p.scenario.duration_s = positive("--duration", d)?;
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
    let doc = output::PisDocument {
        case,
        pis: &result.pis,
        simulated_time_s: result.simulated_time_s,
        wall_time_s: wall,
        extras: &result.extras,
    };
    output::write_json(&out.join("pis.json"), &doc)?;
    output::write_csv(&out.join("timeseries.csv"), &samples)?;
    output::plot_drop(out, &samples, params.catcher.radial_clearance_m * 1e6, case)?;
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
    output::write_json(&out.join("summary.json"), &serde_json::json!({ "cases": json }))?;
    let md = output::pi_table_markdown(&table);
    std::fs::write(out.join("summary.md"), &md)?;
    out!("{md}");
    Ok(())
}

/// The PIs of one case without writing anything (tests and benches use it).
pub fn case_pis(params: &RigParams, case: &str, duration_s: Option<f64>) -> Result<PerformanceIndices> {
    Ok(run_case(params, &[], case, duration_s, false)?.0.pis)
}
