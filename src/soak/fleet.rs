//! Handing a campaign's episodes to a fleet of rigs: one worker thread per rig runs an episode at
//! a time on it (a `reset_to` request, the rig's `paused` event, a state query, the detectors'
//! alarms to the end); the dispatcher gives each free rig the lowest episode not yet run, keeps
//! every outcome under its episode's index, and re-queues the episode of a rig that died or fell
//! silent so that another rig runs it from the same start. Rigs whose liveliness token comes
//! (back) while the campaign runs are checked and take episodes too: a dropped rig that returns,
//! and with a fleet any new rig. Which rig ran what never reaches a score: an episode's start is
//! a pure function of the campaign's seed, and the scorer reads the outcomes in index order.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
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
    /// What serves this rig for the campaign (its controller, its detector): they stop with the
    /// link, when the rig is dropped or the campaign ends.
    serving: Vec<Box<dyn Send>>,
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
            serving: Vec::new(),
        })
    }

    /// Keeps `guard` (a participant serving this rig) alive as long as the link.
    pub fn keep(&mut self, guard: Box<dyn Send>) {
        self.serving.push(guard);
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
    /// The campaign's id, which its control requests carry (the rig's lease admits them).
    pub campaign_id: String,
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
    // A rig whose token went may have been started again under its id: that is another rig, to
    // be checked before it takes an episode, not this link's.
    if link.gone.load(Ordering::Relaxed) {
        return Err(SoakError::Gone { rig_id: link.id.clone() });
    }
    let ticks = episode_ticks(e, ctx.tick_rate_hz);
    let r = pb::ResetTo {
        start: Some(e.start.clone()),
        speed_rev_per_min: Some(e.speed_rev_per_min),
        seed: Some(e.seed),
        run_ticks: ticks,
        fault_specs: e.fault.iter().map(|f| f.spec.clone()).collect(),
    };
    let epoch = control(s, &link.keys, &ctx.campaign_id, pb::rig_control::Action::ResetTo(r))?.epoch;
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
    let reply = control(s, &link.keys, &ctx.campaign_id, pb::rig_control::Action::Query(true))?;
    // A token gone during the episode: what answered may be another process started under the
    // rig's id; the episode runs again (on this rig once it is checked again, or another).
    if link.gone.load(Ordering::Relaxed) {
        return Err(SoakError::Gone { rig_id: link.id.clone() });
    }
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

/// What the dispatcher hears: from a worker, from the liveliness watch and from the joiner.
enum Msg {
    /// A worker ran (or failed to run) the episode at position `pos` on the rig of slot `rig`.
    Done { rig: usize, pos: usize, result: Result<Outcome> },
    /// A rig's liveliness token came.
    Appeared(String),
    /// A rig checked: taken in (its link), or why not.
    Admitted(String, Result<Box<RigLink>>),
    /// The rigs whose token is alive now.
    Swept(Vec<String>),
}

/// What the joiner is asked.
enum Ask {
    /// Check this rig and take it in.
    Check(String),
    /// List the rigs alive now.
    Sweep,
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
    /// The rig came back after this loss, was checked, and took episodes again from this one
    /// on (none: it did not, or the campaign ended first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejoined_at_episode: Option<u32>,
}

impl RigLoss {
    /// Rig `rig_id` lost at `episode` for `reason`, its episode not yet run again.
    fn new(rig_id: &str, episode: u32, reason: String) -> RigLoss {
        RigLoss { rig_id: rig_id.to_string(), episode, reason, rerun_on: None, rejoined_at_episode: None }
    }
}

/// A rig taken into the campaign after its start: one dropped that came back, or (with a
/// fleet) one that appeared.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RigJoin {
    pub rig_id: String,
    /// The first episode it ran once taken in.
    pub first_episode: u32,
    /// It had been in the campaign and was dropped (false: new to the campaign).
    pub returned: bool,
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
    /// Rigs taken in after the campaign's start (returned or new), so far.
    pub joined: u64,
}

/// Everything the dispatcher ran: per episode position, its outcome if it ran.
pub(super) struct FleetRun {
    pub outcomes: Vec<Option<Outcome>>,
    pub losses: Vec<RigLoss>,
    pub joins: Vec<RigJoin>,
    /// Set when episodes were left and no rig was.
    pub no_rig_left: bool,
}

/// What the dispatcher tells its caller, on its own thread, as it happens.
pub(super) enum Event<'a> {
    /// Episode `pos` ran; `busy` rigs are running one now, `alive` are still in the campaign.
    Ran { pos: usize, outcome: &'a Outcome, busy: usize, alive: usize },
    /// A rig was dropped (its episode runs again).
    Lost(&'a RigLoss),
    /// A rig taken in after the start got its first episode; `alive` are in the campaign now.
    Joined { join: &'a RigJoin, alive: usize },
}

/// How rigs join a running campaign: every liveliness token under `flywheel/v1/*/alive/rig`
/// that comes is a candidate if `allowed` lets it (a dropped rig whose token comes back, or a
/// new one), and so is every rig alive when one is lost (it may have come back before its loss
/// was seen). A candidate is checked by `admit` (its description, then a pause) on a thread of
/// its own before it takes an episode.
pub(super) struct Joining<'a> {
    /// Checks rig `id` and takes it in: its link (with the participants serving it), or why not.
    pub admit: &'a (dyn Fn(&str) -> Result<RigLink> + Sync),
    /// The rigs that may join: `None`, any (a fleet); else these (`--rigs`).
    pub allowed: Option<BTreeSet<String>>,
    /// Rigs another campaign holds: checked again every `retry` (their lease may end).
    pub leased: BTreeSet<String>,
    pub retry: Duration,
}

/// How long a rig's token is looked for before a rig is checked.
const ALIVE_WAIT: Duration = Duration::from_millis(1000);
/// How long a rig taken in is left before its first episode, for the subscriptions of its
/// participants to reach it.
const SETTLE: Duration = Duration::from_millis(300);

/// Runs the episodes of `episodes` without an outcome in `outcomes` (one per episode: those
/// with one ran before and are not run again) on `links` (one worker each), and on the rigs
/// `joining` takes in as the campaign runs, until all have run, the deadline `until` has passed
/// or `on_event` asked to stop (the episodes in flight finish), or no rig is left (and none is
/// being checked). `on_event` is called on this thread for each outcome, each rig lost and each
/// rig joined, in the order they come; returning false stops the campaign.
#[allow(clippy::too_many_arguments)]
pub(super) fn dispatch(
    s: &zenoh::Session,
    links: Vec<RigLink>,
    episodes: &[Episode],
    mut outcomes: Vec<Option<Outcome>>,
    ctx: &EpisodeCtx,
    until: Option<Instant>,
    joining: Option<Joining<'_>>,
    mut on_event: impl FnMut(Event<'_>) -> bool,
) -> FleetRun {
    outcomes.resize(episodes.len(), None);
    let (mut losses, mut joins) = (Vec::new(), Vec::new());
    let mut ids: Vec<String> = links.iter().map(|l| l.id.clone()).collect();
    let (msg_tx, msg_rx) = mpsc::channel::<Msg>();
    // Tokens that come, for the whole campaign.
    let watch = joining.as_ref().and_then(|_| {
        let tx = msg_tx.clone();
        let key = format!("{}/*/alive/rig", crate::transport::keys::PREFIX);
        let sub = s
            .liveliness()
            .declare_subscriber(key)
            .callback(move |t| {
                if t.kind() == zenoh::sample::SampleKind::Put {
                    if let Some(id) = rig_of_token(t.key_expr().as_str()) {
                        let _ = tx.send(Msg::Appeared(id));
                    }
                }
            })
            .wait();
        match sub {
            Ok(sub) => Some(sub),
            Err(e) => {
                tracing::warn!("rigs cannot join this campaign: watching their tokens failed: {e}");
                None
            }
        }
    });
    let no_rig_left = std::thread::scope(|scope| {
        let spawn = |r: usize, link: RigLink| -> std::io::Result<mpsc::Sender<usize>> {
            let (tx, rx) = mpsc::channel::<usize>();
            let done = msg_tx.clone();
            let mut known = ctx.expect.clone();
            let thread = std::thread::Builder::new().name(format!("soak-{}", link.id));
            thread.spawn_scoped(scope, move || {
                for pos in rx {
                    let result = run_episode(s, &link, &episodes[pos], ctx, &mut known);
                    let failed = result.is_err();
                    if done.send(Msg::Done { rig: r, pos, result }).is_err() || failed {
                        break;
                    }
                }
            })?;
            Ok(tx)
        };
        // The joiner: checks candidates one at a time, off the dispatcher's thread.
        let (ask_tx, ask_rx) = mpsc::channel::<Ask>();
        if let Some(j) = &joining {
            let (admit, answer) = (j.admit, msg_tx.clone());
            let thread = std::thread::Builder::new().name("soak-joiner".into());
            let spawned = thread.spawn_scoped(scope, move || {
                for ask in ask_rx {
                    let m = match ask {
                        Ask::Sweep => Msg::Swept(alive_rigs(s).unwrap_or_default()),
                        Ask::Check(id) => {
                            let r = if alive_rigs(s).is_ok_and(|a| a.contains(&id)) {
                                admit(&id).map(Box::new).inspect(|_| std::thread::sleep(SETTLE))
                            } else {
                                Err(SoakError::Gone { rig_id: id.clone() })
                            };
                            Msg::Admitted(id, r)
                        }
                    };
                    if answer.send(m).is_err() {
                        break;
                    }
                }
            });
            if let Err(e) = spawned {
                tracing::warn!("rigs cannot join this campaign: its joiner thread could not start: {e}");
            }
        }
        let mut jobs: Vec<Option<mpsc::Sender<usize>>> = Vec::with_capacity(links.len());
        for (r, link) in links.into_iter().enumerate() {
            match spawn(r, link) {
                Ok(tx) => jobs.push(Some(tx)),
                Err(e) => {
                    jobs.push(None);
                    let reason = format!("its worker thread could not start: {e}");
                    let loss = RigLoss::new(&ids[r], 0, reason);
                    on_event(Event::Lost(&loss));
                    losses.push(loss);
                }
            }
        }
        let mut queue: VecDeque<usize> = (0..episodes.len()).filter(|&p| outcomes[p].is_none()).collect();
        // Free rigs, lowest index first.
        let mut free: Vec<usize> = (0..jobs.len()).rev().filter(|&r| jobs[r].is_some()).collect();
        // Rigs taken in that have not had an episode yet: whether each had been dropped.
        let mut fresh: BTreeMap<usize, bool> = BTreeMap::new();
        // Candidates being checked, and sweeps asked for.
        let (mut checking, mut sweeps) = (BTreeSet::<String>::new(), 0usize);
        let (mut busy, mut stopping) = (0usize, false);
        let mut leased = joining.as_ref().map(|j| j.leased.clone()).unwrap_or_default();
        let retry = joining.as_ref().map_or(Duration::from_secs(5), |j| j.retry);
        let mut next_retry = Instant::now() + retry;
        let allowed =
            |id: &str| joining.as_ref().is_some_and(|j| j.allowed.as_ref().is_none_or(|a| a.contains(id)));
        loop {
            while !stopping && !queue.is_empty() {
                let Some(r) = free.pop() else { break };
                let pos = queue.pop_front().expect("not empty");
                match jobs[r].as_ref().map(|tx| tx.send(pos)) {
                    Some(Ok(())) => {
                        busy += 1;
                        if let Some(returned) = fresh.remove(&r) {
                            let join = RigJoin {
                                rig_id: ids[r].clone(),
                                first_episode: episodes[pos].index,
                                returned,
                            };
                            let alive = jobs.iter().filter(|j| j.is_some()).count();
                            stopping |= !on_event(Event::Joined { join: &join, alive });
                            joins.push(join);
                        }
                    }
                    _ => {
                        queue.push_front(pos);
                        jobs[r] = None;
                        let reason = "its worker thread ended".to_string();
                        let episode = episodes[pos].index;
                        let loss = RigLoss::new(&ids[r], episode, reason);
                        stopping |= !on_event(Event::Lost(&loss));
                        losses.push(loss);
                    }
                }
            }
            if busy == 0 {
                // Done, stopped, or no rig free: then only a rig being checked can go on.
                let waiting = !checking.is_empty() || sweeps > 0;
                if queue.is_empty() || stopping || !waiting {
                    break;
                }
            }
            if Instant::now() >= next_retry {
                next_retry = Instant::now() + retry;
                // Rigs held by another campaign, looked at again.
                for id in std::mem::take(&mut leased) {
                    if !stopping && ask_tx.send(Ask::Check(id.clone())).is_ok() {
                        checking.insert(id);
                    }
                }
            }
            let m = match msg_rx.recv_timeout(next_retry.saturating_duration_since(Instant::now())) {
                Ok(m) => m,
                Err(mpsc::RecvTimeoutError::Timeout) => continue,
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            };
            // Is `id` a rig that may join now (allowed, not in the campaign, not being checked)?
            let candidate = |id: &str, checking: &BTreeSet<String>, jobs: &[Option<mpsc::Sender<usize>>]| {
                allowed(id)
                    && !checking.contains(id)
                    && !ids.iter().zip(jobs).any(|(i, j)| i == id && j.is_some())
            };
            match m {
                Msg::Done { rig, pos, result: Ok(o) } => {
                    busy -= 1;
                    free.push(rig);
                    free.sort_unstable_by(|a, b| b.cmp(a));
                    let alive = jobs.iter().filter(|j| j.is_some()).count();
                    let go_on = on_event(Event::Ran { pos, outcome: &o, busy, alive });
                    outcomes[pos] = Some(o);
                    stopping |= !go_on || until.is_some_and(|t| Instant::now() >= t);
                }
                Msg::Done { rig, pos, result: Err(e) } => {
                    busy -= 1;
                    queue.push_front(pos);
                    queue.make_contiguous().sort_unstable();
                    jobs[rig] = None;
                    tracing::warn!(rig = %ids[rig], episode = episodes[pos].index, "rig dropped: {e}");
                    let episode = episodes[pos].index;
                    let reason = e.to_string();
                    let loss = RigLoss::new(&ids[rig], episode, reason);
                    stopping |= !on_event(Event::Lost(&loss));
                    losses.push(loss);
                    // It, or another, may be back already: its token's return may have come
                    // before its loss was seen.
                    if joining.is_some() && ask_tx.send(Ask::Sweep).is_ok() {
                        sweeps += 1;
                    }
                }
                Msg::Appeared(id) => {
                    if !stopping
                        && candidate(&id, &checking, &jobs)
                        && ask_tx.send(Ask::Check(id.clone())).is_ok()
                    {
                        checking.insert(id);
                    }
                }
                Msg::Swept(alive) => {
                    sweeps -= 1;
                    for id in alive {
                        if !stopping
                            && candidate(&id, &checking, &jobs)
                            && ask_tx.send(Ask::Check(id.clone())).is_ok()
                        {
                            checking.insert(id);
                        }
                    }
                }
                Msg::Admitted(id, Err(e)) => {
                    checking.remove(&id);
                    match e {
                        // Its token went again before it was checked: its return is awaited.
                        SoakError::Gone { .. } => {}
                        SoakError::Leased { .. } => {
                            tracing::debug!(rig = %id, "{e}");
                            leased.insert(id);
                        }
                        e => tracing::warn!(rig = %id, "rig not taken into the campaign: {e}"),
                    }
                }
                Msg::Admitted(id, Ok(link)) => {
                    checking.remove(&id);
                    // A dropped rig takes its place again; a new one comes after the others.
                    let slot = ids.iter().position(|i| *i == id);
                    let r = slot.unwrap_or(ids.len());
                    match spawn(r, *link) {
                        Ok(tx) => {
                            if slot.is_none() {
                                ids.push(id.clone());
                                jobs.push(None);
                            }
                            jobs[r] = Some(tx);
                            tracing::info!(rig = %id, "rig taken into the campaign");
                            fresh.insert(r, slot.is_some());
                            free.push(r);
                            free.sort_unstable_by(|a, b| b.cmp(a));
                        }
                        Err(e) => {
                            tracing::warn!(rig = %id, "rig not taken into the campaign: its worker thread could not start: {e}")
                        }
                    }
                }
            }
        }
        drop(jobs);
        drop(ask_tx);
        !queue.is_empty() && !stopping
    });
    drop(watch);
    FleetRun { outcomes, losses, joins, no_rig_left }
}

/// The rig id of a liveliness token's key (`flywheel/v1/<id>/alive/rig`), if it is one.
pub(super) fn rig_of_token(key: &str) -> Option<String> {
    let rest = key.strip_prefix(crate::transport::keys::PREFIX)?.strip_prefix('/')?;
    let id = rest.strip_suffix("/alive/rig")?;
    crate::transport::keys::check_id(id).ok().map(|()| id.to_string())
}

/// The ids of every rig whose liveliness token is alive now, sorted.
pub(super) fn alive_rigs(s: &zenoh::Session) -> Result<Vec<String>> {
    let key = format!("{}/*/alive/rig", crate::transport::keys::PREFIX);
    let replies = s
        .liveliness()
        .get(&key)
        .timeout(ALIVE_WAIT)
        .wait()
        .map_err(|e| SoakError::Zenoh { what: "looking for rigs", reason: e.to_string() })?;
    let mut ids: Vec<String> = std::iter::from_fn(|| replies.recv().ok())
        .filter_map(|r| r.result().ok().and_then(|s| rig_of_token(s.key_expr().as_str())))
        .collect();
    ids.sort();
    ids.dedup();
    Ok(ids)
}
