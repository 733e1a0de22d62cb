//! Soak-testing fault detectors: campaigns of episodes on the rig service, ground-truth labels,
//! and scores.
//!
//! The runner drives the rig only through the paths a user has: each episode is a `reset_to`
//! control request (start state, speed, the episode's sensor seed, its fault registered at its
//! onset, and the number of ticks to run before pausing); the rig pauses itself at the episode's
//! end. Detectors are any zenoh participants publishing on the `alarm` key; their heartbeats say
//! how far they got, so one that drops out is scored as absent, not as silent. Labels come from
//! the schedule (class, location, onset) and from the rig's events (first contact).

pub mod campaign;
pub mod detector;
mod fleet;
pub mod health;
pub mod journal;
mod rig_control;
pub mod score;

use rig_control::{check_description, claim, control, control_for, discover, wait_for_rig, CONTROL_TIMEOUT};
pub use rig_control::{default_holder, LeaseOptions};

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::rig::controller::ReferenceController;
use crate::rig::{LoopMode, RigConfig};
use crate::rig_params::RigParams;
use crate::transport::keys::RigKeys;
use crate::transport::service::{self, ServiceOptions};
use crate::transport::{node, pb};
use campaign::Episode;
pub use fleet::{Progress, RigJoin, RigLoss};
use score::{AlarmRecord, EpisodeRecord, Label, Score};

/// Which detector the runner scores.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DetectorChoice {
    /// The reference detector, in-process (its own zenoh session).
    Reference,
    /// No detector: the silent detector's score (every fault missed, no false alarm).
    None,
    /// Whatever detectors publish alarms; each is scored.
    External,
}

/// Where a campaign's rig runs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum RigPlace {
    /// Started here as `soak`, on `sessions[0]`, and stopped at the campaign's end.
    #[default]
    Here,
    /// Already serving under these ids on the network `sessions[0]` reaches (`serve --mode
    /// lockstep`, controller id `reference`), each in its own process or host: driven by control
    /// queries alone, each free rig taking the next episode, and left paused at the campaign's end.
    Remote(Vec<String>),
    /// Every rig whose liveliness token is seen under the prefix (waiting up to `wait` for the
    /// first), as [`RigPlace::Remote`]; a rig that appears while the campaign runs joins it.
    Fleet { wait: Duration },
}

/// What the runner needs besides the campaign.
pub struct SoakOptions {
    pub mode: LoopMode,
    /// Where the rig runs.
    pub rig: RigPlace,
    pub detector: DetectorChoice,
    /// How long to wait at an episode's end for a detector's heartbeat before calling it absent.
    pub detector_wait: Duration,
    /// Detector ids to wait for at each episode's end (the reference detector's is implied);
    /// others are scored from the episode they first appear in, absent before.
    pub expect: Vec<String>,
    /// Called after each episode (in the order they finish) with the campaign's counts so far.
    pub progress: Box<dyn FnMut(&Progress)>,
    /// Stop after the episode in progress once this instant has passed; the report covers the
    /// episodes run (a campaign bounded by wall time rather than by its count).
    pub until: Option<Instant>,
    /// The campaign's claim on each rig it uses.
    pub lease: LeaseOptions,
}

/// One rig's share of a campaign.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RigTally {
    pub episodes: u64,
    /// Why it was dropped, if it was (the last time, if it came back and was dropped again).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dropped: Option<String>,
    /// How often it came back after being dropped and took episodes again.
    #[serde(skip_serializing_if = "is_zero")]
    pub rejoins: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// The campaign's result (`soak.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Episodes run and scored.
    pub episodes: u64,
    /// Episodes the campaign holds (more than run when it stopped at its deadline or ran out of
    /// rigs).
    pub planned_episodes: u64,
    pub seed: u64,
    pub fault_free_episodes: u64,
    pub detector: String,
    pub classes: BTreeMap<String, score::ClassScore>,
    pub false_alarms: u64,
    pub false_alarms_per_hour: f64,
    pub confusion: BTreeMap<String, BTreeMap<String, u64>>,
    pub absent_episodes: u64,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub rss_start_mb: f64,
    pub rss_end_mb: f64,
    /// Every detector seen, scored side by side.
    pub detectors: BTreeMap<String, Score>,
    /// Per rig: episodes run, and why it was dropped if it was.
    pub rigs: BTreeMap<String, RigTally>,
    /// Rigs dropped mid-episode; each one's episode ran again on another rig (or on the same
    /// one, come back).
    pub lost_rigs: Vec<RigLoss>,
    /// Rigs taken in after the campaign's start: dropped ones that came back, and new ones.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joined_rigs: Vec<RigJoin>,
    /// Per episode run, in order: the rig that ran it.
    #[serde(skip)]
    pub ran_on: Vec<String>,
    /// Per episode: the schedule, the labels and each detector's alarms.
    #[serde(skip)]
    pub records: BTreeMap<String, Vec<EpisodeRecord>>,
    #[serde(skip)]
    pub digests: Vec<u64>,
}

/// Resident memory of this process [MB] (from /proc; 0 where unavailable).
pub fn rss_mb() -> f64 {
    rss_mb_of("self")
}

/// Resident memory of process `pid` (`"self"`: this one) [MB] (from /proc; 0 where unavailable).
pub fn rss_mb_of(pid: &str) -> f64 {
    let pages = std::fs::read_to_string(format!("/proc/{pid}/statm"))
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .unwrap_or(0.0);
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as f64;
    pages * page / 1e6
}

/// What the runner heard from one detector in one episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Heard {
    /// Its alarms (raised and cleared), in the order they came.
    pub alarms: Vec<AlarmRecord>,
    /// The tick of its last heartbeat.
    pub last_heartbeat: u64,
}

/// A campaign's journal as the runner keeps it (see [`journal`]).
pub struct Journaling {
    /// Where each episode scored and each rig lost is appended, synced, as it happens.
    pub writer: journal::Writer,
    /// What earlier runs of the campaign scored (none for a fresh campaign): those episodes are
    /// not run again, and the report covers them as if they had run now.
    pub scored: Vec<journal::Scored>,
    /// The rigs earlier runs lost.
    pub lost: Vec<RigLoss>,
    /// The rigs earlier runs took in after their start.
    pub joined: Vec<RigJoin>,
    /// Stop after this many episodes scored by this run (the episodes in flight finish): the
    /// journal holds them, as if the process had been killed there.
    pub stop_after: Option<u64>,
}

/// How long a rig's status may be silent (it comes ten times a second, paused or not) before the
/// rig is taken for dead and its episode run elsewhere.
const RIG_SILENCE: Duration = Duration::from_secs(10);

/// Runs `episodes` on the rigs `opts.rig` names — one started here (in `opts.mode`) or rigs
/// serving elsewhere, each free rig taking the next episode — with the reference controller (and
/// the reference detector, if chosen) for each rig as a participant of its own on `sessions[1]`,
/// and scores the detectors. The runner listens on `sessions[0]` (the rig's own session when it
/// runs here: every participant connects to it, so what reaches the rig reaches the runner).
///
/// Which rig ran which episode never changes a score or a digest: every episode starts from a
/// pure function of the seed, and the outcomes are scored in episode order.
pub fn run(
    params: &RigParams,
    cfg: &RigConfig,
    episodes: &[Episode],
    seed: u64,
    sessions: [zenoh::Session; 2],
    opts: SoakOptions,
) -> Result<SoakReport> {
    run_journaled(params, cfg, episodes, seed, sessions, opts, None)
}

/// [`run`], journaling each episode as it is scored, and running only the episodes `journal`'s
/// earlier runs did not score: the report is the one an uninterrupted campaign gives (but for
/// its wall time and memory).
pub fn run_journaled(
    params: &RigParams,
    cfg: &RigConfig,
    episodes: &[Episode],
    seed: u64,
    sessions: [zenoh::Session; 2],
    mut opts: SoakOptions,
    mut journal: Option<&mut Journaling>,
) -> Result<SoakReport> {
    // What earlier runs scored, checked against the schedule before anything starts.
    let mut prior: Vec<Option<fleet::Outcome>> = vec![None; episodes.len()];
    let (mut prior_lost, mut prior_joined) = (Vec::new(), Vec::new());
    if let Some(j) = journal.as_deref() {
        for sc in &j.scored {
            let o = prior_outcome(sc, episodes, cfg.tick_rate_hz, j.writer.path())?;
            prior[sc.episode] = Some(o);
        }
        prior_lost = j.lost.clone();
        prior_joined = j.joined.clone();
    }
    let rss_start = rss_mb();
    let start = Instant::now();
    let [rig_s, peer_s] = sessions;
    let runner_s = rig_s.clone();
    let rig_ids = match &opts.rig {
        RigPlace::Here => vec!["soak".to_string()],
        RigPlace::Remote(ids) => {
            // A rig elsewhere may still be building its physics: its liveliness token comes once
            // its queryables are up.
            for id in ids {
                wait_for_rig(&runner_s, &RigKeys::new(id)?, id, Duration::from_secs(60))?;
            }
            ids.clone()
        }
        RigPlace::Fleet { wait } => discover(&runner_s, *wait)?,
    };
    if rig_ids.is_empty() {
        return Err(SoakError::NoRig { rig_id: "(any)".into(), waited_s: 0.0 });
    }
    // A rig of its own starts first: it waits for its controller, as a rig elsewhere does.
    let handle = match &opts.rig {
        RigPlace::Here => {
            let mut so = ServiceOptions::new("soak", opts.mode, cfg.tick_rate_hz);
            so.ticks = None;
            so.lockstep_timeout = Duration::from_secs(5);
            Some(service::start(params.clone(), cfg.clone(), &rig_s, so)?)
        }
        _ => None,
    };
    // Every rig, at the start or joining later, is checked the same way: it describes itself as
    // a rig of the campaign's configuration, driven from `reference`; then the controller (and
    // the reference detector) serving it start, and it is paused until its first episode.
    let expected = service::describe("", "reference", params, cfg);
    let detector_choice = opts.detector.clone();
    let lease = opts.lease.clone();
    // The rigs whose lease this campaign renews (those in it), and every rig it claimed (released
    // at its end).
    let held = std::sync::Mutex::new(std::collections::BTreeSet::<String>::new());
    let claimed = std::sync::Mutex::new(std::collections::BTreeSet::<String>::new());
    let lock = |m: &'_ std::sync::Mutex<std::collections::BTreeSet<String>>| {
        m.lock().map(|g| g.clone()).unwrap_or_else(|e| e.into_inner().clone())
    };
    let insert = |m: &std::sync::Mutex<std::collections::BTreeSet<String>>, id: &str| {
        m.lock().unwrap_or_else(|e| e.into_inner()).insert(id.to_string());
    };
    let cid = lease.campaign_id.as_str();
    let admit = |id: &str| -> Result<fleet::RigLink> {
        let keys = RigKeys::new(id)?;
        check_description(&runner_s, &keys, id, &expected)?;
        // Claimed before anything serves it: a rig another campaign holds is left alone.
        claim(&runner_s, &keys, &lease, CONTROL_TIMEOUT).map_err(|e| match e {
            SoakError::Refused(reason) => SoakError::Leased { rig_id: id.to_string(), reason },
            e => e,
        })?;
        insert(&claimed, id);
        insert(&held, id);
        let mut link = fleet::RigLink::open(&runner_s, id)?;
        let c = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        link.keep(Box::new(node::serve_controller(&peer_s, id, "reference", c)?));
        if detector_choice == DetectorChoice::Reference {
            let d = detector::ReferenceDetector::new(detector::ReferenceParams::from_config(params, cfg));
            link.keep(Box::new(detector::serve_detector(&peer_s, id, "reference", d)?));
        }
        control(&runner_s, &keys, cid, pb::rig_control::Action::Pause(true))?;
        Ok(link)
    };
    let release_all = || {
        for id in lock(&claimed) {
            let Ok(keys) = RigKeys::new(&id) else { continue };
            let a = pb::rig_control::Action::ReleaseLease(true);
            if let Err(e) = control_for(&runner_s, &keys, cid, a, Duration::from_secs(2)) {
                tracing::debug!(rig = %id, "releasing its lease: {e}");
            }
        }
    };
    let mut links = Vec::with_capacity(rig_ids.len());
    // Rigs another campaign holds: tried again as the campaign runs.
    let mut leased = Vec::new();
    for id in &rig_ids {
        match admit(id) {
            Ok(link) => links.push(link),
            Err(SoakError::Leased { rig_id, reason }) => {
                tracing::warn!(rig = %rig_id, "left out for now: {reason}");
                leased.push((rig_id, reason));
            }
            Err(e) => {
                release_all();
                if let Some(h) = handle {
                    h.stop();
                    let _ = h.join();
                }
                return Err(e);
            }
        }
    }
    if links.is_empty() {
        release_all();
        if let Some(h) = handle {
            h.stop();
            let _ = h.join();
        }
        let each: Vec<String> = leased.iter().map(|(id, why)| format!("`{id}`: {why}")).collect();
        return Err(SoakError::AllLeased { refusals: each.join("; ") });
    }
    let leased: std::collections::BTreeSet<String> = leased.into_iter().map(|(id, _)| id).collect();
    // Let the participants' subscriptions propagate before the first episode.
    std::thread::sleep(Duration::from_millis(300));
    let joining = match &opts.rig {
        RigPlace::Here => None,
        RigPlace::Remote(ids) => Some(fleet::Joining {
            admit: &admit,
            allowed: Some(ids.iter().cloned().collect()),
            leased,
            retry: lease.renew_every(),
        }),
        RigPlace::Fleet { .. } => {
            Some(fleet::Joining { admit: &admit, allowed: None, leased, retry: lease.renew_every() })
        }
    };

    let mut expect: Vec<String> = opts.expect.clone();
    if opts.detector == DetectorChoice::Reference && !expect.iter().any(|d| d == "reference") {
        expect.insert(0, "reference".into());
    }
    // Detectors earlier runs heard are waited for from the first episode on, as they would have
    // been had the campaign not stopped.
    let mut wait_for = expect.clone();
    for o in prior.iter().flatten() {
        for d in o.heard.keys() {
            if !wait_for.contains(d) {
                wait_for.push(d.clone());
            }
        }
    }
    let ctx = fleet::EpisodeCtx {
        tick_rate_hz: cfg.tick_rate_hz,
        detector_wait: opts.detector_wait,
        expect: wait_for,
        silence: RIG_SILENCE,
        campaign_id: lease.campaign_id.clone(),
    };
    let mut p = Progress { planned: episodes.len() as u64, ..Progress::default() };
    let count = |p: &mut Progress, e: &Episode, o: &fleet::Outcome| {
        let rec = base_record(e, o, cfg.tick_rate_hz);
        p.faults += rec.label.is_some() as u64;
        let primary = expect.first().or_else(|| o.heard.keys().next());
        if let Some(h) = primary.and_then(|d| o.heard.get(d)) {
            let r = with_heard(&rec, Some(h), end_beat(o.ticks));
            let s = score::score("progress", std::slice::from_ref(&r));
            p.detections += s.classes.values().map(|c| c.detected).sum::<u64>();
            p.false_alarms += s.false_alarms;
        }
        p.done += 1;
    };
    for (e, o) in episodes.iter().zip(&prior) {
        if let Some(o) = o {
            count(&mut p, e, o);
        }
    }
    let progress = &mut opts.progress;
    let (mut ran_now, mut journal_error) = (0u64, None);
    let stop_after = journal.as_deref().and_then(|j| j.stop_after);
    let stop_renewing = std::sync::atomic::AtomicBool::new(false);
    // The leases of the rigs in the campaign, renewed on a thread of their own: a campaign held
    // up (its progress callback, a long detector wait) keeps its rigs.
    let renew = || {
        let every = lease.renew_every();
        let mut next = Instant::now() + every;
        while !stop_renewing.load(std::sync::atomic::Ordering::Relaxed) {
            if Instant::now() < next {
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
            next += every;
            for id in lock(&held) {
                let Ok(keys) = RigKeys::new(&id) else { continue };
                if let Err(e) = claim(&runner_s, &keys, &lease, every) {
                    tracing::warn!(rig = %id, "renewing its lease: {e}");
                }
            }
        }
    };
    let run = std::thread::scope(|sc| {
        let renewer = std::thread::Builder::new().name("soak-lease".into()).spawn_scoped(sc, renew);
        if let Err(e) = &renewer {
            tracing::warn!("the leases cannot be renewed: their thread could not start: {e}");
        }
        let r = fleet::dispatch(&runner_s, links, episodes, prior, &ctx, opts.until, joining, |ev| {
            if let fleet::Event::Lost(l) = &ev {
                held.lock().unwrap_or_else(|e| e.into_inner()).remove(&l.rig_id);
            }
            let line = match ev {
                fleet::Event::Ran { pos, outcome: o, busy, alive } => {
                    count(&mut p, &episodes[pos], o);
                    (p.rigs_busy, p.rigs) = (busy, alive);
                    progress(&p);
                    ran_now += 1;
                    journal::Line::Episode(journal::Scored {
                        episode: pos,
                        rig: o.rig.clone(),
                        record: base_record(&episodes[pos], o, cfg.tick_rate_hz),
                        first_contact_s: o.first_contact_s,
                        heard: o.heard.clone(),
                        line: 0,
                    })
                }
                fleet::Event::Lost(l) => journal::Line::Lost(l.clone()),
                fleet::Event::Joined { join, alive } => {
                    p.rigs = alive;
                    p.joined += 1;
                    progress(&p);
                    journal::Line::Joined(join.clone())
                }
            };
            if let Some(j) = journal.as_deref_mut() {
                if let Err(e) = j.writer.write(&line) {
                    // A campaign whose journal cannot be written would not survive its process.
                    journal_error.get_or_insert(e);
                    return false;
                }
            }
            stop_after.is_none_or(|k| ran_now < k)
        });
        stop_renewing.store(true, std::sync::atomic::Ordering::Relaxed);
        r
    });
    // Released for the next campaign (a rig's lease would expire by itself otherwise).
    release_all();
    // A paused loop still checks the stop flag.
    if let Some(handle) = handle {
        handle.stop();
        handle.join()?;
    }
    if let Some(e) = journal_error {
        return Err(e.into());
    }

    // Scored in episode order, whichever rig ran which.
    let ran: Vec<(&Episode, &fleet::Outcome)> =
        episodes.iter().zip(&run.outcomes).filter_map(|(e, o)| o.as_ref().map(|o| (e, o))).collect();
    let base: Vec<EpisodeRecord> = ran.iter().map(|(e, o)| base_record(e, o, cfg.tick_rate_hz)).collect();
    let mut known = expect;
    for (_, o) in &ran {
        for d in o.heard.keys() {
            if !known.contains(d) {
                known.push(d.clone());
            }
        }
    }
    let records: BTreeMap<String, Vec<EpisodeRecord>> = known
        .iter()
        .map(|d| {
            let v = base
                .iter()
                .zip(&ran)
                .map(|(r, (_, o))| with_heard(r, o.heard.get(d), end_beat(o.ticks)))
                .collect();
            (d.clone(), v)
        })
        .collect();
    let silent: Vec<EpisodeRecord> =
        base.iter().map(|r| EpisodeRecord { present: true, ..r.clone() }).collect();
    let mut detectors: BTreeMap<String, Score> =
        records.iter().map(|(d, r)| (d.clone(), score::score(d, r))).collect();
    let primary = match opts.detector {
        DetectorChoice::None => score::score("none", &silent),
        _ => known.first().and_then(|d| detectors.get(d).cloned()).unwrap_or_else(|| {
            // An external run that no detector joined: every episode absent.
            let mut absent = silent.clone();
            absent.iter_mut().for_each(|r| r.present = false);
            score::score("external", &absent)
        }),
    };
    if opts.detector == DetectorChoice::None {
        detectors.insert("none".into(), primary.clone());
    }
    let mut rigs: BTreeMap<String, RigTally> =
        rig_ids.iter().map(|id| (id.clone(), RigTally::default())).collect();
    for (_, o) in &ran {
        rigs.entry(o.rig.clone()).or_default().episodes += 1;
    }
    let mut lost_rigs = prior_lost;
    lost_rigs.extend(run.losses);
    let mut joined_rigs = prior_joined;
    joined_rigs.extend(run.joins);
    for l in &mut lost_rigs {
        let ran = episodes.iter().zip(&run.outcomes).find(|(e, o)| e.index == l.episode && o.is_some());
        l.rerun_on = ran.and_then(|(_, o)| o.as_ref()).map(|o| o.rig.clone());
        l.rejoined_at_episode = None;
        rigs.entry(l.rig_id.clone()).or_default().dropped = Some(l.reason.clone());
    }
    // Each return follows its rig's earliest loss not yet followed by one.
    for j in joined_rigs.iter().filter(|j| j.returned) {
        let t = rigs.entry(j.rig_id.clone()).or_default();
        t.rejoins += 1;
        if let Some(l) =
            lost_rigs.iter_mut().find(|l| l.rig_id == j.rig_id && l.rejoined_at_episode.is_none())
        {
            l.rejoined_at_episode = Some(j.first_episode);
        }
    }
    let report = SoakReport {
        episodes: ran.len() as u64,
        planned_episodes: episodes.len() as u64,
        seed,
        fault_free_episodes: ran.iter().filter(|(e, _)| e.fault.is_none()).count() as u64,
        detector: primary.detector.clone(),
        classes: primary.classes.clone(),
        false_alarms: primary.false_alarms,
        false_alarms_per_hour: primary.false_alarms_per_hour,
        confusion: primary.confusion.clone(),
        absent_episodes: primary.absent_episodes,
        simulated_time_s: ran.iter().map(|(_, o)| o.ticks as f64 / cfg.tick_rate_hz).sum(),
        wall_time_s: start.elapsed().as_secs_f64(),
        rss_start_mb: rss_start,
        rss_end_mb: rss_mb(),
        detectors,
        rigs,
        lost_rigs,
        joined_rigs,
        ran_on: ran.iter().map(|(_, o)| o.rig.clone()).collect(),
        records,
        digests: ran.iter().map(|(_, o)| o.state_digest).collect(),
    };
    if run.no_rig_left {
        return Err(SoakError::NoRigLeft { report: Box::new(report) });
    }
    Ok(report)
}

/// The outcome a journaled episode stands for, checked against the schedule.
fn prior_outcome(
    sc: &journal::Scored,
    episodes: &[Episode],
    tick_rate_hz: f64,
    path: &std::path::Path,
) -> Result<fleet::Outcome> {
    let corrupt = |reason: String| journal::JournalError::Corrupt {
        path: path.display().to_string(),
        line: sc.line,
        reason,
    };
    let e = episodes
        .get(sc.episode)
        .ok_or_else(|| corrupt(format!("episode {}, but the campaign has {}", sc.episode, episodes.len())))?;
    let o = fleet::Outcome {
        rig: sc.rig.clone(),
        ticks: sc.record.ticks,
        state_digest: sc.record.state_digest,
        first_contact_s: sc.first_contact_s,
        heard: sc.heard.clone(),
    };
    let expected = base_record(e, &o, tick_rate_hz);
    let same_label = match (&expected.label, &sc.record.label) {
        (Some(a), Some(b)) => (&a.class, &a.location, a.onset_tick) == (&b.class, &b.location, b.onset_tick),
        (None, None) => true,
        _ => false,
    };
    if expected.index != sc.record.index || sc.record.ticks != episode_ticks(e, tick_rate_hz) || !same_label {
        return Err(corrupt(format!(
            "episode {} does not match the campaign's schedule (index {}, {} ticks, label {:?}; the \
             schedule's: index {}, {} ticks, label {:?})",
            sc.episode,
            sc.record.index,
            sc.record.ticks,
            sc.record.label,
            expected.index,
            episode_ticks(e, tick_rate_hz),
            expected.label
        ))
        .into());
    }
    Ok(o)
}

/// The tick of an episode's last heartbeat.
fn end_beat(ticks: u64) -> u64 {
    ticks - ticks % detector::HEARTBEAT_TICKS
}

/// An episode's record before any detector's alarms: its label, length and end state.
fn base_record(e: &Episode, o: &fleet::Outcome, tick_rate_hz: f64) -> EpisodeRecord {
    let label = e.fault.as_ref().map(|f| Label {
        class: f.class.clone(),
        location: f.location.clone(),
        onset_tick: (f.onset_s * tick_rate_hz - 1e-9).ceil().max(0.0) as u64 + 1,
        first_contact_s: o.first_contact_s,
    });
    EpisodeRecord {
        index: e.index,
        ticks: o.ticks,
        tick_rate_hz,
        label,
        alarms: Vec::new(),
        present: false,
        state_digest: o.state_digest,
    }
}

/// An episode's record as one detector saw it: present if it reported to the end.
fn with_heard(base: &EpisodeRecord, h: Option<&Heard>, end_beat: u64) -> EpisodeRecord {
    EpisodeRecord {
        alarms: h.map(|h| h.alarms.clone()).unwrap_or_default(),
        present: h.is_some_and(|h| h.last_heartbeat >= end_beat),
        ..base.clone()
    }
}

/// Why a campaign stopped.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    #[error("{what}: {reason}")]
    Zenoh { what: &'static str, reason: String },
    #[error(transparent)]
    Node(#[from] crate::transport::node::NodeError),
    #[error(transparent)]
    Keys(#[from] crate::transport::keys::IdError),
    #[error("the rig's reply: {0}")]
    Reply(#[from] crate::transport::codec::CodecError),
    #[error("no answer to a control request: the rig is gone, or did not answer within 30 s")]
    NoAnswer,
    #[error("rig `{rig_id}` not found: no liveliness token within {waited_s:.0} s")]
    NoRig { rig_id: String, waited_s: f64 },
    #[error("the rig answered a control request with an error reply")]
    ErrorReply,
    #[error("the rig refused: {0}")]
    Refused(String),
    #[error("rig `{rig_id}` is gone: its liveliness token went (stopped, crashed or out of reach)")]
    Gone { rig_id: String },
    #[error("rig `{rig_id}` is held by another campaign: {reason}")]
    Leased { rig_id: String, reason: String },
    #[error(
        "every rig is held by another campaign ({refusals}); wait for its leases to end or use other rigs"
    )]
    AllLeased { refusals: String },
    #[error("rig `{rig_id}` cannot serve this campaign: {what}")]
    Mismatch { rig_id: String, what: String },
    #[error("rig `{rig_id}` fell silent: no status for {silent_s:.1} s")]
    Silent { rig_id: String, silent_s: f64 },
    #[error("no rig left after {} of {} episodes ({})", .report.episodes, .report.planned_episodes, losses(&.report.lost_rigs))]
    NoRigLeft { report: Box<SoakReport> },
    #[error("the campaign's journal: {0}")]
    Journal(#[from] journal::JournalError),
    #[error("episode {index}: the rig did not reach tick {ticks} within an hour")]
    Stalled { index: u32, ticks: u64 },
    #[error("episode {index}: the rig paused at epoch {epoch} tick {tick}, expected {expected_epoch}/{expected_tick}")]
    PausedElsewhere { index: u32, epoch: u64, tick: u64, expected_epoch: u64, expected_tick: u64 },
}

pub type Result<T, E = SoakError> = std::result::Result<T, E>;

fn losses(l: &[RigLoss]) -> String {
    let each: Vec<String> =
        l.iter().map(|l| format!("`{}` in episode {}: {}", l.rig_id, l.episode, l.reason)).collect();
    each.join("; ")
}

/// Ticks of an episode: its duration rounded up to whole heartbeats.
pub fn episode_ticks(e: &Episode, tick_rate_hz: f64) -> u64 {
    let t = (e.duration_s * tick_rate_hz).ceil() as u64;
    t.div_ceil(detector::HEARTBEAT_TICKS) * detector::HEARTBEAT_TICKS
}
