//! Handing a campaign's episodes to a fleet of rigs: one worker thread per rig runs an episode at
//! a time on it (a `reset_to` request, the rig's `paused` event, a state query, the detectors'
//! alarms to the end); the dispatcher gives each free rig the lowest episode not yet run, keeps
//! every outcome under its episode's index, and re-queues the episode of a rig that died or fell
//! silent so that another rig runs it from the same start. Which rig ran what never reaches a
//! score: an episode's start is a pure function of the campaign's seed, and the scorer reads the
//! outcomes in index order.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use zenoh::Wait;

use super::campaign::Episode;
use super::score::AlarmRecord;
use super::{control, detector, episode_ticks, Heard, Result, SoakError};
use crate::rig::RigEvent;
use crate::transport::codec::{self, Wire};
use crate::transport::keys::RigKeys;
use crate::transport::pb;

type Fifo = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// What the runner hears from one rig: its events and alarms, and when its status last came.
pub(super) struct RigLink {
    pub id: String,
    keys: RigKeys,
    events: Fifo,
    alarms: Fifo,
    /// Milliseconds after `clock` of the rig's last status (it comes ten times a second, paused
    /// or not, while the rig lives).
    last_status_ms: Arc<AtomicU64>,
    clock: Instant,
    /// Set when the rig's liveliness token goes (it stopped, crashed or fell out of reach).
    gone: Arc<AtomicBool>,
    _status: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::pubsub::Subscriber<()>,
}

impl RigLink {
    pub fn open(s: &zenoh::Session, rig_id: &str) -> Result<RigLink> {
        let keys = RigKeys::new(rig_id)?;
        let z = |what: &'static str| move |e: zenoh::Error| SoakError::Zenoh { what, reason: e.to_string() };
        let fifo = |key: String, what: &'static str| {
            s.declare_subscriber(key).with(zenoh::handlers::FifoChannel::new(100_000)).wait().map_err(z(what))
        };
        let alarms = fifo(keys.alarm(), "subscribing to alarms")?;
        let events = fifo(keys.event(), "subscribing to events")?;
        let clock = Instant::now();
        let last_status_ms = Arc::new(AtomicU64::new(0));
        let l2 = last_status_ms.clone();
        let status = s
            .declare_subscriber(keys.status())
            .callback(move |_| l2.store(clock.elapsed().as_millis() as u64, Ordering::Relaxed))
            .wait()
            .map_err(z("subscribing to status"))?;
        let gone = Arc::new(AtomicBool::new(false));
        let g2 = gone.clone();
        let alive = s
            .liveliness()
            .declare_subscriber(keys.alive_rig())
            .callback(move |t| {
                if t.kind() == zenoh::sample::SampleKind::Delete {
                    g2.store(true, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(z("watching the rig's liveliness token"))?;
        Ok(RigLink {
            id: rig_id.to_string(),
            keys,
            events,
            alarms,
            last_status_ms,
            clock,
            gone,
            _status: status,
            _alive: alive,
        })
    }

    /// How long since the rig's last status (since the link opened if none came yet).
    fn silent_for(&self) -> Duration {
        let last = Duration::from_millis(self.last_status_ms.load(Ordering::Relaxed));
        self.clock.elapsed().saturating_sub(last)
    }
}

/// What the workers need besides their rig.
pub(super) struct EpisodeCtx {
    pub tick_rate_hz: f64,
    pub detector_wait: Duration,
    /// Detectors waited for at each episode's end from the first one on.
    pub expect: Vec<String>,
    /// A rig whose status has not come for this long is taken for dead.
    pub silence: Duration,
}

/// One episode as run on one rig.
#[derive(Debug, Clone)]
pub(super) struct Outcome {
    pub rig: String,
    pub ticks: u64,
    pub state_digest: u64,
    pub first_contact_s: Option<f64>,
    pub heard: BTreeMap<String, Heard>,
}

/// Runs episode `e` on `link`'s rig. `known`: the detectors this rig has been heard from (or is
/// expected to be), waited for at the episode's end; newcomers join it.
fn run_episode(
    s: &zenoh::Session,
    link: &RigLink,
    e: &Episode,
    ctx: &EpisodeCtx,
    known: &mut Vec<String>,
) -> Result<Outcome> {
    let ticks = episode_ticks(e, ctx.tick_rate_hz);
    let r = pb::ResetTo {
        start: Some(e.start.clone()),
        speed_rev_per_min: Some(e.speed_rev_per_min),
        seed: Some(e.seed),
        run_ticks: ticks,
        fault_specs: e.fault.iter().map(|f| f.spec.clone()).collect(),
    };
    let epoch = control(s, &link.keys, pb::rig_control::Action::ResetTo(r))?.epoch;
    let epoch_start = Instant::now();
    // The rig pauses itself at the episode's end and says so; its first contact comes as an event
    // of the same epoch.
    let mut first_contact_s = None;
    loop {
        let Ok(Some(sample)) = link.events.recv_timeout(Duration::from_millis(200)) else {
            if link.gone.load(Ordering::Relaxed) {
                return Err(SoakError::Gone { rig_id: link.id.clone() });
            }
            let silent = link.silent_for();
            if silent > ctx.silence {
                return Err(SoakError::Silent { rig_id: link.id.clone(), silent_s: silent.as_secs_f64() });
            }
            if epoch_start.elapsed() > Duration::from_secs(3600) {
                return Err(SoakError::Stalled { index: e.index, ticks });
            }
            continue;
        };
        let Ok(ev) = pb::RigEvent::from_wire(sample.payload().to_bytes().as_ref()) else { continue };
        if ev.header.as_ref().is_none_or(|h| h.epoch != epoch) {
            continue;
        }
        match codec::decode_event(&ev) {
            Ok(RigEvent::FirstContact { time_s }) => first_contact_s = first_contact_s.or(Some(time_s)),
            Ok(RigEvent::Paused { .. }) => break,
            _ => {}
        }
    }
    let reply = control(s, &link.keys, pb::rig_control::Action::Query(true))?;
    if reply.epoch != epoch || reply.tick != ticks {
        return Err(SoakError::PausedElsewhere {
            index: e.index,
            epoch: reply.epoch,
            tick: reply.tick,
            expected_epoch: epoch,
            expected_tick: ticks,
        });
    }
    // Collect what the detectors said, waiting for each to report to the end.
    let mut heard: BTreeMap<String, Heard> = BTreeMap::new();
    let end_beat = ticks - ticks % detector::HEARTBEAT_TICKS;
    let wait_start = Instant::now();
    loop {
        while let Ok(Some(sample)) = link.alarms.try_recv() {
            let Ok(a) = pb::Alarm::from_wire(sample.payload().to_bytes().as_ref()) else { continue };
            if a.epoch != epoch || crate::transport::keys::check_id(&a.detector_id).is_err() {
                continue;
            }
            // An alarm names the rig it is about; one published on this rig's key about another
            // is a detector's mistake, not this episode's alarm.
            if !a.rig_id.is_empty() && a.rig_id != link.id {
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
        let limit = if known.is_empty() { Duration::from_millis(200) } else { ctx.detector_wait };
        if (done && !known.is_empty()) || wait_start.elapsed() > limit {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(Outcome { rig: link.id.clone(), ticks, state_digest: reply.state_digest, first_contact_s, heard })
}

/// What the dispatcher hears from a worker.
struct Done {
    rig: usize,
    pos: usize,
    result: Result<Outcome>,
}

/// A rig dropped from the campaign.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RigLoss {
    pub rig_id: String,
    /// The episode it was running.
    pub episode: u32,
    pub reason: String,
    /// The rig that ran that episode again (none: the campaign ended first).
    pub rerun_on: Option<String>,
}

/// The dispatcher's state as the progress callback sees it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Progress {
    pub done: u64,
    pub planned: u64,
    pub faults: u64,
    pub detections: u64,
    pub false_alarms: u64,
    /// Rigs running an episode now, and rigs still in the campaign.
    pub rigs_busy: usize,
    pub rigs: usize,
}

/// Everything the dispatcher ran: per episode position, its outcome if it ran.
pub(super) struct FleetRun {
    pub outcomes: Vec<Option<Outcome>>,
    pub losses: Vec<RigLoss>,
    /// Set when episodes were left and no rig was.
    pub no_rig_left: bool,
}

/// What the dispatcher tells its caller, on its own thread, as it happens.
pub(super) enum Event<'a> {
    /// Episode `pos` ran; `busy` rigs are running one now, `alive` are still in the campaign.
    Ran { pos: usize, outcome: &'a Outcome, busy: usize, alive: usize },
    /// A rig was dropped (its episode runs again).
    Lost(&'a RigLoss),
}

/// Runs the episodes of `episodes` without an outcome in `outcomes` (one per episode: those
/// with one ran before and are not run again) on `links` (one worker each) until all have run,
/// the deadline `until` has passed or `on_event` asked to stop (the episodes in flight finish),
/// or no rig is left. `on_event` is called on this thread for each outcome and each rig lost, in
/// the order they come; returning false stops the campaign.
pub(super) fn dispatch(
    s: &zenoh::Session,
    links: Vec<RigLink>,
    episodes: &[Episode],
    mut outcomes: Vec<Option<Outcome>>,
    ctx: &EpisodeCtx,
    until: Option<Instant>,
    mut on_event: impl FnMut(Event<'_>) -> bool,
) -> FleetRun {
    let n = links.len();
    outcomes.resize(episodes.len(), None);
    let mut losses = Vec::new();
    let ids: Vec<String> = links.iter().map(|l| l.id.clone()).collect();
    let (done_tx, done_rx) = mpsc::channel::<Done>();
    let no_rig_left = std::thread::scope(|scope| {
        let mut jobs: Vec<Option<mpsc::Sender<usize>>> = Vec::with_capacity(n);
        for (r, link) in links.into_iter().enumerate() {
            let (tx, rx) = mpsc::channel::<usize>();
            jobs.push(Some(tx));
            let done = done_tx.clone();
            let mut known = ctx.expect.clone();
            let thread = std::thread::Builder::new().name(format!("soak-{}", link.id));
            let spawned = thread.spawn_scoped(scope, move || {
                for pos in rx {
                    let result = run_episode(s, &link, &episodes[pos], ctx, &mut known);
                    let failed = result.is_err();
                    if done.send(Done { rig: r, pos, result }).is_err() || failed {
                        break;
                    }
                }
            });
            if let Err(e) = spawned {
                jobs[r] = None;
                let reason = format!("its worker thread could not start: {e}");
                let loss = RigLoss { rig_id: ids[r].clone(), episode: 0, reason, rerun_on: None };
                on_event(Event::Lost(&loss));
                losses.push(loss);
            }
        }
        drop(done_tx);
        let mut queue: VecDeque<usize> = (0..episodes.len()).filter(|&p| outcomes[p].is_none()).collect();
        // Free rigs, lowest index first.
        let mut free: Vec<usize> = (0..n).rev().filter(|&r| jobs[r].is_some()).collect();
        let (mut busy, mut stopping) = (0usize, false);
        loop {
            while !stopping && !queue.is_empty() {
                let Some(r) = free.pop() else { break };
                let pos = queue.pop_front().expect("not empty");
                match jobs[r].as_ref().map(|tx| tx.send(pos)) {
                    Some(Ok(())) => busy += 1,
                    _ => {
                        queue.push_front(pos);
                        jobs[r] = None;
                        let reason = "its worker thread ended".to_string();
                        let episode = episodes[pos].index;
                        let loss = RigLoss { rig_id: ids[r].clone(), episode, reason, rerun_on: None };
                        stopping |= !on_event(Event::Lost(&loss));
                        losses.push(loss);
                    }
                }
            }
            if busy == 0 {
                break;
            }
            let Ok(d) = done_rx.recv() else { break };
            busy -= 1;
            match d.result {
                Ok(o) => {
                    free.push(d.rig);
                    free.sort_unstable_by(|a, b| b.cmp(a));
                    let alive = jobs.iter().filter(|j| j.is_some()).count();
                    let go_on = on_event(Event::Ran { pos: d.pos, outcome: &o, busy, alive });
                    outcomes[d.pos] = Some(o);
                    stopping |= !go_on || until.is_some_and(|t| Instant::now() >= t);
                }
                Err(e) => {
                    queue.push_front(d.pos);
                    queue.make_contiguous().sort_unstable();
                    jobs[d.rig] = None;
                    tracing::warn!(rig = %ids[d.rig], episode = episodes[d.pos].index, "rig dropped: {e}");
                    let episode = episodes[d.pos].index;
                    let reason = e.to_string();
                    let loss = RigLoss { rig_id: ids[d.rig].clone(), episode, reason, rerun_on: None };
                    stopping |= !on_event(Event::Lost(&loss));
                    losses.push(loss);
                }
            }
        }
        drop(jobs);
        !queue.is_empty() && !stopping
    });
    FleetRun { outcomes, losses, no_rig_left }
}
