//! `flywheel-hil soak`: a campaign of episodes on the rig service, scored; writes `soak.json`,
//! `episodes.json`, `soak.md` and `latency.png` at its end, and `journal.jsonl` as it goes (each
//! episode synced as it is scored), from which `soak --resume` finishes a campaign whose process
//! was killed.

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
use crate::soak::journal::{self, Header, HeaderInput, Writer};
use crate::soak::{self, DetectorChoice, Journaling, SoakOptions, SoakReport};

/// Which rigs run the campaign.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rigs {
    /// One started in this process.
    Here,
    /// These, serving elsewhere.
    Named(Vec<String>),
    /// Every rig alive under the prefix.
    Fleet,
}

/// What `soak` is asked to do.
pub struct SoakArgs<'a> {
    pub rigs: Rigs,
    /// Stop after this many minutes of wall time.
    pub for_minutes: Option<f64>,
    /// The campaign file (none: the bundled one, or on a resume the journal's).
    pub campaign: Option<&'a Path>,
    pub episodes: Option<u32>,
    pub seed: Option<u64>,
    /// The loop mode (none: lockstep, or on a resume the journal's).
    pub mode: Option<LoopMode>,
    /// `reference`, `none` or `external` (none: reference, or on a resume the journal's).
    pub detector: Option<&'a str>,
    /// External detectors' ids to wait for at each episode's end (empty on a resume: the
    /// journal's).
    pub expect: &'a [String],
    pub out: &'a Path,
    pub progress: bool,
    /// Resume the campaign journaled in `out`: run only the episodes it has not scored; options
    /// given must agree with its header.
    pub resume: bool,
    /// Stop after this many episodes scored by this run, leaving the journal and no report, as
    /// if the process had been killed there.
    pub stop_after: Option<u64>,
    /// How long each rig's lease lasts [s] (renewed six times as often; 30 s when absent): a
    /// campaign killed holds its rigs this long.
    pub lease_s: Option<f64>,
}

/// Opens the runner's session and the controllers' and reference detectors'. With the rig here:
/// the rig's (listening; the runner shares it) and one connected to it. With rigs elsewhere: one
/// session as `z` describes (a client of the fleet's router, say) for all.
fn sessions(z: &ZenohArgs, rigs: &Rigs) -> Result<[zenoh::Session; 2]> {
    if *rigs != Rigs::Here {
        let s = z.open()?;
        return Ok([s.clone(), s]);
    }
    let (rig, peer) = z.hub_and_peer()?;
    Ok([rig.open()?, peer.open()?])
}

/// Runs the campaign (or on a resume what its journal has not scored), journaling each episode,
/// and writes the reports; returns the report.
pub fn soak_job(src: &RigSource, z: &ZenohArgs, a: SoakArgs<'_>) -> Result<SoakReport> {
    let journal_path = journal::path_in(a.out);
    let earlier = if a.resume {
        if !journal_path.exists() {
            bail!("--resume {}: no {} there, so nothing to resume", a.out.display(), journal::FILE);
        }
        Some(journal::read(&journal_path)?)
    } else {
        refuse_unfinished(&journal_path, a.out)?;
        None
    };
    let head = earlier.as_ref().map(|j| &j.header);
    // On a resume, what is not given comes from the journal's header.
    let mut c = match (a.campaign, head) {
        (None, Some(h)) => h.campaign().context("the journal's header")?,
        (path, _) => Campaign::load(path)?,
    };
    if let Some(n) = a.episodes {
        c.episodes = n;
    }
    if let Some(s) = a.seed {
        c.seed = s;
    }
    c.validate().map_err(|m| anyhow::anyhow!("campaign: {m}"))?;
    let detector_name = a.detector.or(head.map(|h| h.detector.as_str())).unwrap_or("reference");
    let detector = match detector_name {
        "reference" => DetectorChoice::Reference,
        "none" => DetectorChoice::None,
        "external" => DetectorChoice::External,
        other => anyhow::bail!("--detector `{other}`: expected reference, none or external"),
    };
    let expect: Vec<String> = match head {
        Some(h) if a.expect.is_empty() => h.detector_ids.clone(),
        _ => a.expect.to_vec(),
    };
    let mode = a.mode.or(head.map(|h| h.mode)).unwrap_or(LoopMode::Lockstep);
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let params = config::with_case(&params, "I-3", &src.set)?;
    if mode == LoopMode::Free {
        bail!(
            "--mode free: the rig would not wait for the controller's answers, so an episode's rotor \
             drops on late commands instead of on its fault and the detector's touchdown alarms would \
             be false; use lockstep (the default) or paced"
        );
    }
    let until = match a.for_minutes {
        Some(m) if m.is_finite() && m > 0.0 => {
            Some(std::time::Instant::now() + Duration::from_secs_f64(m * 60.0))
        }
        Some(m) => bail!("--for-minutes {m}: expected a positive number of minutes"),
        None => None,
    };
    let place = match &a.rigs {
        Rigs::Here => soak::RigPlace::Here,
        Rigs::Named(ids) => {
            for id in ids {
                crate::transport::keys::check_id(id).map_err(|e| anyhow::anyhow!("--rigs: {e}"))?;
            }
            soak::RigPlace::Remote(ids.clone())
        }
        Rigs::Fleet => soak::RigPlace::Fleet { wait: Duration::from_secs(30) },
    };
    let lease_s = a.lease_s.unwrap_or(30.0);
    if !(1.0..=crate::transport::service::MAX_LEASE_S).contains(&lease_s) {
        bail!("--lease {lease_s}: expected 1 to {} seconds", crate::transport::service::MAX_LEASE_S);
    }
    let mut lease = soak::LeaseOptions::new(&format!("{}, out {}", soak::default_holder(), a.out.display()));
    lease.duration = Duration::from_secs_f64(lease_s);
    if let Some(h) = head.filter(|h| !h.campaign_id.is_empty()) {
        // The same campaign: the leases its killed run holds are taken over, not waited out.
        lease.campaign_id = h.campaign_id.clone();
    }
    std::fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let schedule = c.schedule();
    let header = Header::new(&HeaderInput {
        campaign: &c,
        schedule: &schedule,
        params: &params,
        cfg: &cfg,
        detector: detector_name,
        detector_ids: &expect,
        mode,
        rig_config: src.config.as_deref(),
        rig_set: &src.set,
        campaign_id: &lease.campaign_id,
    })?;
    let mut journaling = match &earlier {
        None => Journaling {
            writer: Writer::create(&journal_path, &header)?,
            scored: Vec::new(),
            lost: Vec::new(),
            joined: Vec::new(),
            stop_after: a.stop_after,
        },
        Some(j) => {
            let differences = j.header.differences(&header);
            if !differences.is_empty() {
                let path = journal_path.display().to_string();
                return Err(journal::JournalError::Mismatch { path, differences }.into());
            }
            if let Some(t) = &j.torn {
                tracing::warn!(
                    "{}: line {} is torn ({} bytes: {}), as a process killed while writing it leaves it; \
                     dropped, its episode runs again",
                    journal_path.display(),
                    t.line,
                    t.bytes,
                    t.reason
                );
            }
            Journaling {
                writer: Writer::append(j)?,
                scored: j.scored.clone(),
                lost: j.lost.clone(),
                joined: j.joined.clone(),
                stop_after: a.stop_after,
            }
        }
    };
    let bar = if a.progress { ProgressBar::new(schedule.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} episodes · {msg} · {elapsed}, ends in ~{eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b2 = bar.clone();
    let opts = SoakOptions {
        mode,
        rig: place,
        detector,
        detector_wait: Duration::from_secs(if detector_name == "external" { 3 } else { 20 }),
        expect,
        until,
        lease,
        progress: Box::new(move |p| {
            b2.set_position(p.done);
            b2.set_message(format!(
                "{}/{} rigs busy · {} faults, {} detected, {} false alarms",
                p.rigs_busy, p.rigs, p.faults, p.detections, p.false_alarms
            ));
        }),
    };
    bar.set_position(journaling.scored.len() as u64);
    let sessions = sessions(z, &a.rigs)?;
    let result = soak::run_journaled(&params, &cfg, &schedule, c.seed, sessions, opts, Some(&mut journaling));
    bar.finish_and_clear();
    match result {
        // Stopped on purpose before its end: the journal holds what it scored, as after a kill.
        Ok(report) if a.stop_after.is_some() && report.episodes < report.planned_episodes => Ok(report),
        Ok(report) => {
            write_reports(a.out, &schedule, &report)?;
            journaling.writer.write(&journal::Line::End { episodes: report.episodes })?;
            Ok(report)
        }
        // What was scored before the last rig went is written, then the error said.
        Err(soak::SoakError::NoRigLeft { report }) => {
            write_reports(a.out, &schedule, &report)?;
            Err(soak::SoakError::NoRigLeft { report }).with_context(|| {
                format!("the campaign stopped; {} holds what it scored", a.out.join("soak.json").display())
            })
        }
        Err(e) => Err(e.into()),
    }
}

/// Refuses to start a campaign afresh over the journal of one that did not finish (its process
/// killed, say): that would throw its episodes away.
fn refuse_unfinished(path: &Path, out: &Path) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let (what, done) = match journal::read(path) {
        Ok(j) if j.ended => return Ok(()),
        Ok(j) => (
            format!("an unfinished campaign ({} of {} episodes scored)", j.scored.len(), j.header.episodes),
            true,
        ),
        Err(e) => (format!("a journal that cannot be read ({e})"), false),
    };
    let how =
        if done { format!("resume it with `soak --resume {}`, or ", out.display()) } else { String::new() };
    bail!("{} holds {what}: {how}remove it to start the campaign afresh", path.display())
}

/// Writes `soak.json`, `episodes.json`, `soak.md` and `latency.png`.
fn write_reports(out: &Path, schedule: &[soak::campaign::Episode], report: &SoakReport) -> Result<()> {
    crate::output::write_json(&out.join("soak.json"), report)?;
    crate::output::write_json(&out.join("episodes.json"), &(schedule, &report.records))?;
    std::fs::write(out.join("soak.md"), markdown(report))
        .with_context(|| format!("writing {}", out.join("soak.md").display()))?;
    latency_plot(report, &out.join("latency.png"))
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
    if r.rigs.len() > 1 || !r.lost_rigs.is_empty() || !r.joined_rigs.is_empty() {
        let each: Vec<String> = r.rigs.iter().map(|(id, t)| format!("`{id}` {}", t.episodes)).collect();
        s += &format!("Episodes per rig: {}.\n\n", each.join(", "));
        for l in &r.lost_rigs {
            let then = match &l.rerun_on {
                Some(r) => format!("the episode ran again on `{r}`"),
                None => "the campaign ended before the episode ran again".to_string(),
            };
            s += &format!(
                "Rig `{}` was dropped in episode {} ({}); {then}.\n\n",
                l.rig_id, l.episode, l.reason
            );
            if let Some(e) = l.rejoined_at_episode {
                s += &format!("Rig `{}` came back and took episodes again from episode {e}.\n\n", l.rig_id);
            }
        }
        for j in r.joined_rigs.iter().filter(|j| !j.returned) {
            s += &format!("Rig `{}` joined the campaign at episode {}.\n\n", j.rig_id, j.first_episode);
        }
    }
    if r.episodes < r.planned_episodes {
        s += &format!("{} of the campaign's {} episodes ran.\n\n", r.episodes, r.planned_episodes);
    }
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
    crate::output::register_fonts();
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
