//! `flywheel-hil soak`: a campaign of episodes on the rig service, scored; writes `soak.json`,
//! `soak.md` and `latency.png`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;

use super::net::ZenohArgs;
use super::RigSource;
use crate::config;
use crate::rig::LoopMode;
use crate::soak::campaign::Campaign;
use crate::soak::{self, DetectorChoice, SoakOptions, SoakReport};

/// What `soak` is asked to do.
pub struct SoakArgs<'a> {
    pub campaign: Option<&'a Path>,
    pub episodes: Option<u32>,
    pub seed: Option<u64>,
    pub mode: LoopMode,
    pub detector: &'a str,
    /// External detectors' ids to wait for at each episode's end.
    pub expect: &'a [String],
    pub out: &'a Path,
    pub progress: bool,
}

/// Opens the rig's session (listening; the runner shares it) and the controller's and reference
/// detector's.
fn sessions(z: &ZenohArgs) -> Result<[zenoh::Session; 2]> {
    let (rig, peer) = z.hub_and_peer()?;
    Ok([rig.open()?, peer.open()?])
}

/// Runs the campaign and writes the reports; returns the report.
pub fn soak_job(src: &RigSource, z: &ZenohArgs, a: SoakArgs<'_>) -> Result<SoakReport> {
    let mut c = Campaign::load(a.campaign)?;
    if let Some(n) = a.episodes {
        c.episodes = n;
    }
    if let Some(s) = a.seed {
        c.seed = s;
    }
    c.validate().map_err(|m| anyhow::anyhow!("campaign: {m}"))?;
    let detector = match a.detector {
        "reference" => DetectorChoice::Reference,
        "none" => DetectorChoice::None,
        "external" => DetectorChoice::External,
        other => anyhow::bail!("--detector `{other}`: expected reference, none or external"),
    };
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let params = config::with_case(&params, "I-3", &src.set)?;
    if a.mode == LoopMode::Free {
        bail!(
            "--mode free: the rig would not wait for the controller's answers, so an episode's rotor \
             drops on late commands instead of on its fault and the detector's touchdown alarms would \
             be false; use lockstep (the default) or paced"
        );
    }
    std::fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let schedule = c.schedule();
    let bar = if a.progress { ProgressBar::new(schedule.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} episodes · {msg} · {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b2 = bar.clone();
    let opts = SoakOptions {
        mode: a.mode,
        rig: soak::RigPlace::Here,
        detector,
        detector_wait: Duration::from_secs(if a.detector == "external" { 3 } else { 20 }),
        expect: a.expect.to_vec(),
        progress: Box::new(move |done, faults, det, fa| {
            b2.set_position(done);
            b2.set_message(format!("{faults} faults, {det} detected, {fa} false alarms"));
        }),
    };
    let report = soak::run(&params, &cfg, &schedule, c.seed, sessions(z)?, opts)?;
    bar.finish_and_clear();
    crate::report::write_json(&a.out.join("soak.json"), &report)?;
    crate::report::write_json(&a.out.join("episodes.json"), &(&schedule, &report.records))?;
    std::fs::write(a.out.join("soak.md"), markdown(&report))
        .with_context(|| format!("writing {}", a.out.join("soak.md").display()))?;
    latency_plot(&report, &a.out.join("latency.png"))?;
    Ok(report)
}

fn opt(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{:.1}", x * 1e3))
}

/// The Markdown report.
pub fn markdown(r: &SoakReport) -> String {
    let mut s = format!(
        "# Soak: detector `{}`\n\n{} episodes ({} fault-free), seed {}, {:.1} s simulated in {:.1} s wall; \
         resident memory {:.1} → {:.1} MB.\n\n",
        r.detector,
        r.episodes,
        r.fault_free_episodes,
        r.seed,
        r.simulated_time_s,
        r.wall_time_s,
        r.rss_start_mb,
        r.rss_end_mb
    );
    s += "| class | injected | detected | latency p50 (ms) | p95 (ms) | max (ms) | touched down |\n|---|---:|---:|---:|---:|---:|---:|\n";
    for (k, c) in &r.classes {
        s += &format!(
            "| {k} | {} | {} | {} | {} | {} | {} |\n",
            c.injected,
            c.detected,
            opt(c.latency_s_p50),
            opt(c.latency_s_p95),
            opt(c.latency_s_max),
            c.touched_down
        );
    }
    s += &format!(
        "\nFalse alarms: {} ({:.1} per simulated hour of fault-free exposure). Absent episodes: {}.\n\n",
        r.false_alarms, r.false_alarms_per_hour, r.absent_episodes
    );
    let mut cols: Vec<&String> = r.confusion.values().flat_map(|m| m.keys()).collect();
    cols.sort();
    cols.dedup();
    s += "Confusion (rows: injected; columns: the first class alarmed after the onset)\n\n| injected |";
    for c in &cols {
        s += &format!(" {c} |");
    }
    s += &format!("\n|---|{}\n", "---:|".repeat(cols.len()));
    for (k, m) in &r.confusion {
        s += &format!("| {k} |");
        for c in &cols {
            s += &format!(" {} |", m.get(*c).copied().unwrap_or(0));
        }
        s += "\n";
    }
    s += "\n![detection latency](latency.png)\n";
    s
}

/// Detection latency per class (one dot per detection).
fn latency_plot(r: &SoakReport, path: &PathBuf) -> Result<()> {
    let Some(score) = r.detectors.get(&r.detector) else { return Ok(()) };
    let classes: Vec<&String> = r.classes.keys().collect();
    crate::report::register_fonts();
    let max = score.latencies.values().flatten().fold(1e-3f64, |a, &b| a.max(b)) * 1e3 * 1.1;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("detection latency — detector {}", r.detector), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(classes.len().max(1) as f64 - 0.5), 0f64..max)?;
    let names = classes.clone();
    chart
        .configure_mesh()
        .x_labels(classes.len().max(1))
        .x_label_formatter(&|x| names.get(x.round() as usize).map(|s| s.to_string()).unwrap_or_default())
        .y_desc("latency after onset (ms)")
        .draw()?;
    for (i, c) in classes.iter().enumerate() {
        if let Some(v) = score.latencies.get(*c) {
            chart.draw_series(v.iter().map(|&l| Circle::new((i as f64, l * 1e3), 4, BLUE.filled())))?;
        }
    }
    root.present()?;
    Ok(())
}
