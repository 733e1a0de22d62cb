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
pub mod health;
pub mod score;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crate::transport::codec::Wire;
use serde::Serialize;
use zenoh::Wait;

use crate::model::params::RigParams;
use crate::rig::controller::ReferenceController;
use crate::rig::{LoopMode, RigConfig};
use crate::transport::keys::RigKeys;
use crate::transport::service::{self, ServiceOptions};
use crate::transport::{node, pb};
use campaign::Episode;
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
    /// Already serving under this id on the network `sessions[0]` reaches (`serve --mode
    /// lockstep`, controller id `reference`): driven by its control queries alone, and left
    /// paused at the campaign's end.
    Remote(String),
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
    /// Called after each episode with (episodes done, faults, detections, false alarms).
    pub progress: Box<dyn FnMut(u64, u64, u64, u64)>,
}

/// The campaign's result (`soak.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    pub episodes: u64,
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

/// What the runner heard from one detector in the current episode.
#[derive(Default)]
struct Heard {
    alarms: Vec<AlarmRecord>,
    last_heartbeat: u64,
}

/// Runs `episodes` on a rig service started here (in `opts.mode`) with the reference controller
/// (and the reference detector, if chosen) as a participant of its own on `sessions[1]`, and
/// scores the detectors. The runner shares the rig's session, `sessions[0]`: every participant
/// connects to the rig, so what reaches the rig reaches the runner.
pub fn run(
    params: &RigParams,
    cfg: &RigConfig,
    episodes: &[Episode],
    seed: u64,
    sessions: [zenoh::Session; 2],
    mut opts: SoakOptions,
) -> Result<SoakReport> {
    let rss_start = rss_mb();
    let start = Instant::now();
    let [rig_s, peer_s] = sessions;
    let runner_s = rig_s.clone();
    let rig_id = match &opts.rig {
        RigPlace::Here => "soak".to_string(),
        RigPlace::Remote(id) => id.clone(),
    };
    let rig_id = rig_id.as_str();
    let keys = RigKeys::new(rig_id)?;
    let _ctl = node::serve_controller(
        &peer_s,
        rig_id,
        "reference",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )?;
    let _det = match opts.detector {
        DetectorChoice::Reference => Some(detector::serve_detector(
            &peer_s,
            rig_id,
            "reference",
            detector::ReferenceDetector::new(detector::ReferenceParams::from_config(params, cfg)),
        )?),
        _ => None,
    };
    let alarms = runner_s
        .declare_subscriber(keys.alarm())
        .with(zenoh::handlers::FifoChannel::new(100_000))
        .wait()
        .map_err(|e| SoakError::Zenoh { what: "subscribing to alarms", reason: e.to_string() })?;
    let events = runner_s
        .declare_subscriber(keys.event())
        .with(zenoh::handlers::FifoChannel::new(100_000))
        .wait()
        .map_err(|e| SoakError::Zenoh { what: "subscribing to events", reason: e.to_string() })?;

    let mut so = ServiceOptions::new(rig_id, opts.mode, cfg.tick_rate_hz);
    so.ticks = None;
    so.lockstep_timeout = Duration::from_secs(5);
    let handle = match &opts.rig {
        RigPlace::Here => Some(service::start(params.clone(), cfg.clone(), &rig_s, so)?),
        RigPlace::Remote(_) => {
            // A rig elsewhere may still be building its physics: its liveliness token comes once
            // its queryables are up.
            wait_for_rig(&runner_s, &keys, rig_id, Duration::from_secs(60))?;
            None
        }
    };
    // Pause the rig until the first episode is set up (it started on the configured start).
    control(&runner_s, &keys, pb::rig_control::Action::Pause(true))?;
    // Let the participants' subscriptions propagate before the first episode.
    std::thread::sleep(Duration::from_millis(300));

    let mut digests = Vec::new();
    // Per episode: the base record (label, ticks, digest) and what each detector said.
    let mut base: Vec<EpisodeRecord> = Vec::new();
    let mut heard_all: Vec<BTreeMap<String, Heard>> = Vec::new();
    let mut known: Vec<String> = opts.expect.clone();
    if opts.detector == DetectorChoice::Reference && !known.iter().any(|d| d == "reference") {
        known.insert(0, "reference".into());
    }
    let (mut faults, mut detections, mut false_alarms, mut sim_s) = (0u64, 0u64, 0u64, 0.0);
    for (n, e) in episodes.iter().enumerate() {
        let ticks = episode_ticks(e, cfg.tick_rate_hz);
        let r = pb::ResetTo {
            start: Some(e.start.clone()),
            speed_rev_per_min: Some(e.speed_rev_per_min),
            seed: Some(e.seed),
            run_ticks: ticks,
            fault_specs: e.fault.iter().map(|f| f.spec.clone()).collect(),
        };
        let epoch = control(&runner_s, &keys, pb::rig_control::Action::ResetTo(r))
            .map_err(|source| SoakError::Episode { index: e.index, source: Box::new(source) })?
            .epoch;
        let epoch_start = Instant::now();
        // The rig pauses itself at the episode's end and says so; its first contact comes as an
        // event of the same epoch.
        let mut first_contact = None;
        loop {
            let Ok(Some(s)) = events.recv_timeout(Duration::from_secs(1)) else {
                if epoch_start.elapsed() > Duration::from_secs(3600) {
                    return Err(SoakError::Stalled { index: e.index, ticks });
                }
                continue;
            };
            let Ok(ev) = pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()) else { continue };
            if ev.header.as_ref().is_none_or(|h| h.epoch != epoch) {
                continue;
            }
            match ev.kind.as_str() {
                "first_contact" => {
                    let t = serde_json::from_str::<serde_json::Value>(&ev.detail_json)
                        .ok()
                        .and_then(|v| v["time_s"].as_f64());
                    first_contact = first_contact.or(t);
                }
                "paused" => break,
                _ => {}
            }
        }
        let reply = control(&runner_s, &keys, pb::rig_control::Action::Query(true))?;
        if reply.epoch != epoch || reply.tick != ticks {
            return Err(SoakError::PausedElsewhere {
                index: e.index,
                epoch: reply.epoch,
                tick: reply.tick,
                expected_epoch: epoch,
                expected_tick: ticks,
            });
        }
        digests.push(reply.state_digest);
        // Collect what the detectors said, waiting for each to report to the end.
        let mut heard: BTreeMap<String, Heard> = BTreeMap::new();
        let end_beat = ticks - ticks % detector::HEARTBEAT_TICKS;
        let wait_start = Instant::now();
        loop {
            while let Ok(Some(s)) = alarms.try_recv() {
                let Ok(a) = pb::Alarm::from_wire(s.payload().to_bytes().as_ref()) else { continue };
                if a.epoch != epoch || crate::transport::keys::check_id(&a.detector_id).is_err() {
                    continue;
                }
                if !known.contains(&a.detector_id) {
                    known.push(a.detector_id.clone());
                }
                let h = heard.entry(a.detector_id.clone()).or_default();
                match pb::alarm::State::try_from(a.state) {
                    Ok(pb::alarm::State::Heartbeat) => h.last_heartbeat = h.last_heartbeat.max(a.tick),
                    Ok(st) if a.tick <= ticks => h.alarms.push(AlarmRecord {
                        tick: a.tick,
                        class: a.fault_class,
                        location: a.location,
                        raised: st == pb::alarm::State::Raised,
                    }),
                    _ => {}
                }
            }
            let done = known.iter().all(|d| heard.get(d).is_some_and(|h| h.last_heartbeat >= end_beat));
            // With no detector known yet, give newcomers a moment rather than the whole wait.
            let limit = if known.is_empty() { Duration::from_millis(200) } else { opts.detector_wait };
            if (done && !known.is_empty()) || wait_start.elapsed() > limit {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let label = e.fault.as_ref().map(|f| Label {
            class: f.class.clone(),
            location: f.location.clone(),
            onset_tick: (f.onset_s * cfg.tick_rate_hz - 1e-9).ceil().max(0.0) as u64 + 1,
            first_contact_s: first_contact,
        });
        faults += label.is_some() as u64;
        let rec = EpisodeRecord {
            index: e.index,
            ticks,
            tick_rate_hz: cfg.tick_rate_hz,
            label,
            alarms: Vec::new(),
            present: false,
            state_digest: reply.state_digest,
        };
        if let Some(h) = known.first().and_then(|d| heard.get(d)) {
            let r = with_heard(&rec, Some(h), end_beat);
            let s = score::score("progress", std::slice::from_ref(&r));
            detections += s.classes.values().map(|c| c.detected).sum::<u64>();
            false_alarms += s.false_alarms;
        }
        base.push(rec);
        heard_all.push(heard);
        sim_s += ticks as f64 / cfg.tick_rate_hz;
        (opts.progress)(n as u64 + 1, faults, detections, false_alarms);
    }
    // A paused loop still checks the stop flag.
    if let Some(handle) = handle {
        handle.stop();
        handle.join()?;
    }

    let end_beats: Vec<u64> = base.iter().map(|r| r.ticks - r.ticks % detector::HEARTBEAT_TICKS).collect();
    let records: BTreeMap<String, Vec<EpisodeRecord>> = known
        .iter()
        .map(|d| {
            let v = base
                .iter()
                .zip(&heard_all)
                .zip(&end_beats)
                .map(|((r, h), &eb)| with_heard(r, h.get(d), eb))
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
    Ok(SoakReport {
        episodes: episodes.len() as u64,
        seed,
        fault_free_episodes: episodes.iter().filter(|e| e.fault.is_none()).count() as u64,
        detector: primary.detector.clone(),
        classes: primary.classes.clone(),
        false_alarms: primary.false_alarms,
        false_alarms_per_hour: primary.false_alarms_per_hour,
        confusion: primary.confusion.clone(),
        absent_episodes: primary.absent_episodes,
        simulated_time_s: sim_s,
        wall_time_s: start.elapsed().as_secs_f64(),
        rss_start_mb: rss_start,
        rss_end_mb: rss_mb(),
        detectors,
        records,
        digests,
    })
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
    #[error("the rig did not answer a control request within 30 s")]
    NoAnswer,
    #[error("rig `{rig_id}` not found: no liveliness token within {waited_s:.0} s")]
    NoRig { rig_id: String, waited_s: f64 },
    #[error("the rig answered a control request with an error reply")]
    ErrorReply,
    #[error("the rig refused: {0}")]
    Refused(String),
    #[error("episode {index}: {source}")]
    Episode { index: u32, source: Box<SoakError> },
    #[error("episode {index}: the rig did not reach tick {ticks} within an hour")]
    Stalled { index: u32, ticks: u64 },
    #[error("episode {index}: the rig paused at epoch {epoch} tick {tick}, expected {expected_epoch}/{expected_tick}")]
    PausedElsewhere { index: u32, epoch: u64, tick: u64, expected_epoch: u64, expected_tick: u64 },
}

pub type Result<T, E = SoakError> = std::result::Result<T, E>;

/// Ticks of an episode: its duration rounded up to whole heartbeats.
pub fn episode_ticks(e: &Episode, tick_rate_hz: f64) -> u64 {
    let t = (e.duration_s * tick_rate_hz).ceil() as u64;
    t.div_ceil(detector::HEARTBEAT_TICKS) * detector::HEARTBEAT_TICKS
}

/// One rig-control request; an error reply is an error.
/// Waits until rig `rig_id`'s liveliness token is seen, up to `limit`.
fn wait_for_rig(s: &zenoh::Session, keys: &RigKeys, rig_id: &str, limit: Duration) -> Result<()> {
    let start = Instant::now();
    while start.elapsed() < limit {
        let replies = s
            .liveliness()
            .get(keys.alive_rig())
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| SoakError::Zenoh { what: "looking for the rig", reason: e.to_string() })?;
        if replies.recv().is_ok_and(|r| r.result().is_ok()) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Err(SoakError::NoRig { rig_id: rig_id.to_string(), waited_s: limit.as_secs_f64() })
}

fn control(s: &zenoh::Session, keys: &RigKeys, a: pb::rig_control::Action) -> Result<pb::ControlReply> {
    let r = s
        .get(keys.control())
        .payload(pb::RigControl { action: Some(a) }.to_wire())
        .timeout(Duration::from_secs(30))
        .wait()
        .map_err(|e| SoakError::Zenoh { what: "a control query", reason: e.to_string() })?;
    let reply = r.recv().map_err(|_| SoakError::NoAnswer)?;
    let bytes = reply.result().map_err(|_| SoakError::ErrorReply)?.payload().to_bytes();
    let m = pb::ControlReply::from_wire(bytes.as_ref())?;
    if !m.error.is_empty() {
        return Err(SoakError::Refused(m.error));
    }
    Ok(m)
}
