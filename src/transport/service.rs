//! The rig as a zenoh participant: bytes in and out of the rig's one loop
//! ([`crate::rig::runner`]), which arms, paces and keeps the timing contract in every mode.
//!
//! Threads and queues (the loop never waits on the network inside a tick):
//! - **rig-loop** (spawned here, optionally pinned, `SCHED_FIFO`, memory locked) runs the loop
//!   behind a [`ZenohPort`]. It publishes the fast sample itself (express, real-time priority; in
//!   real time congestion *drops*: a late sample is worthless and must never block the loop; in
//!   every other mode it blocks, so every sample reaches every subscriber) and hands every slower
//!   message to the outbox through a bounded queue with `try_send` — a full queue drops and
//!   counts, it never waits.
//! - **rig-outbox** publishes truth, thermocouples, status and events (data priority, not
//!   express, congestion *block*: throughput and completeness matter there, and zenoh batches
//!   them) and sends the replies to fault and control queries.
//! - zenoh's own threads run the callbacks: a command is decoded and checked there (its sender,
//!   its epoch, that it answers a published sample) and goes to the loop through a bounded queue,
//!   stamped with its arrival; fault and control queries land in a bounded queue the loop drains
//!   before each tick; the description is answered from bytes built once.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use super::codec::Wire;
use serde::Serialize;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::Wait;

use super::node::{NodeError, RESEND};
use super::{codec, keys::RigKeys, pb};
use crate::model::params::RigParams;
use crate::rig::clock::{Clock, RealClock, SLACK_NS};
use crate::rig::controller::Observation;
use crate::rig::faults::{self, FaultState};
use crate::rig::runner::{self, Answer, LoopControl, LoopError, LoopStatus, Port, RunOptions, Window};
use crate::rig::sensors::Channel;
use crate::rig::{GroundTruth, LoopMode, Rig, RigConfig, RigEvent};

pub use crate::rig::runner::Percentiles;

/// Real-time host settings for the loop thread. Each degrades to a warning where the machine
/// does not permit it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RtOptions {
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
    /// Run the loop thread `SCHED_FIFO` at this priority (1–99).
    pub fifo_priority: Option<i32>,
    /// Lock the process's memory (`mlockall`) so the loop never page-faults.
    pub lock_memory: bool,
}

/// How the service runs.
#[derive(Debug, Clone)]
pub struct ServiceOptions {
    pub rig_id: String,
    pub mode: LoopMode,
    /// Ticks to run; `None` runs until [`ServiceHandle::stop`].
    pub ticks: Option<u64>,
    /// The controller the rig arms with and drives from; commands from any other id are refused
    /// and counted.
    pub controller_id: String,
    /// Lockstep and paced: how long a tick waits for its due answer before running without it.
    pub lockstep_timeout: Duration,
    /// How long arming waits for the controller's first answer (a controller takes a moment to
    /// find the rig).
    pub arm_timeout: Duration,
    /// Paced: simulated seconds per wall second.
    pub speed: f64,
    /// The last part of every wait that the loop spends polling (yielding) instead of in an OS
    /// wait, whose wake-up can be late by about this much on a loaded machine. Polling keeps the
    /// tick on time but takes a core from the controller on a small machine.
    pub poll_slack: Duration,
    /// A status message every this many ticks.
    pub status_every_ticks: u64,
    pub rt: RtOptions,
    /// Faults registered before the first tick (now or at their time).
    pub faults: Vec<(faults::Fault, Option<f64>)>,
    /// When the run will end [s] (the drop PIs' final-whirl window ends there).
    pub run_end_s: Option<f64>,
    /// Keep every decimated ground truth for the caller (the demo's plots).
    pub keep_truth: bool,
}

impl ServiceOptions {
    pub fn new(rig_id: &str, mode: LoopMode, tick_rate_hz: f64) -> Self {
        Self {
            rig_id: rig_id.to_string(),
            mode,
            ticks: None,
            controller_id: "reference".into(),
            lockstep_timeout: Duration::from_secs(2),
            arm_timeout: Duration::from_secs(30),
            speed: 1.0,
            poll_slack: Duration::from_nanos(SLACK_NS),
            // 10 status messages a second.
            status_every_ticks: (tick_rate_hz / 10.0).round().max(1.0) as u64,
            rt: RtOptions::default(),
            faults: Vec::new(),
            run_end_s: None,
            keep_truth: false,
        }
    }
}

/// An orbit radius at each catcher plane [µm].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Orbit {
    pub top: f64,
    pub bottom: f64,
}

/// What the service saw over the whole run (the `rig.json` of the demo).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServiceReport {
    pub mode: String,
    pub tick_rate_hz: f64,
    /// The timing contract's delay d (`rig.command_delay_ticks`).
    pub command_delay_ticks: u32,
    /// False when the overload policy judged the run invalid; `invalid_reason` says why.
    pub valid: bool,
    pub invalid_reason: Option<String>,
    pub ticks: u64,
    /// Wall time of the run (armed, not paused) [s].
    pub wall_time_s: f64,
    pub achieved_rate_hz: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    pub overruns: u64,
    pub overruns_rig: u64,
    pub overruns_machine: u64,
    pub max_overrun_streak: u64,
    pub max_lag_us: f64,
    /// Task execution time per tick: wall time and the loop thread's CPU time.
    pub tet_wall: Percentiles,
    pub tet_cpu: Percentiles,
    /// The loop thread's CPU time per tick split in two: the rig's tick (physics, sensors,
    /// faults) and the rest (encoding and publishing the sample, the slow outputs, statistics).
    pub tet_cpu_physics: Percentiles,
    pub tet_cpu_io: Percentiles,
    /// Sample published → its answer received.
    pub round_trip: Percentiles,
    /// Per tick, the wall time spent waiting for the due answer, and that wait's share of the
    /// tick [%].
    pub controller_wait: Percentiles,
    pub controller_wait_s: f64,
    pub controller_share_p50_pct: f64,
    pub controller_share_p99_pct: f64,
    /// Ticks that had an answer due; of them, on time (there at the tick's start), waited for
    /// (came within the wait), late (held the last one).
    pub commands_due: u64,
    pub commands_on_time: u64,
    pub commands_waited: u64,
    pub late_commands: u64,
    pub max_late_streak: u64,
    /// Streak length → how many late streaks of that length.
    pub late_streaks: std::collections::BTreeMap<u64, u64>,
    /// Answers that came after their tick (never applied).
    pub late_arrivals: u64,
    /// Ticks run without their due answer (= `late_commands`).
    pub missed_commands: u64,
    pub last_answered_tick: u64,
    /// Times the loop armed (once per epoch).
    pub armings: u64,
    /// Messages that did not decode or failed the checks (commands, fault and control requests).
    pub rejected_messages: u64,
    /// Commands refused by the rig itself (see the rig's checks).
    pub rejected_commands: u64,
    /// Commands from a controller id other than the armed one.
    pub foreign_commands: u64,
    pub duplicate_commands: u64,
    /// Answers from another epoch.
    pub stale_commands: u64,
    /// Answers to samples not yet published.
    pub unpublished_commands: u64,
    pub dropped_outputs: u64,
    pub fault_requests: u64,
    pub control_requests: u64,
    pub watchdog_events: u64,
    pub first_contact_s: Option<f64>,
    pub bearing_failed_at_s: Option<f64>,
    /// Largest healthy orbit at the top and bottom catcher planes [µm].
    pub levitated_max_orbit_um: Orbit,
    /// Wall-clock task execution time per tick [µs] (the full percentiles are in `tet_wall`).
    pub tet_p50_us: f64,
    pub tet_p99_us: f64,
    pub tet_max_us: f64,
    /// Real-time settings that could not be applied.
    pub warnings: Vec<String>,
}

/// What a finished service hands back.
pub struct ServiceOutput {
    pub rig: Rig,
    /// The run's report; after a physics error, up to the tick that failed.
    pub report: ServiceReport,
    /// The physics error that ended the run (already published as a `physics_error` event and
    /// an invalid final status); `None` when the run ended as asked.
    pub physics_error: Option<String>,
    /// The decimated ground truth, when [`ServiceOptions::keep_truth`] asked for it.
    pub truth: Vec<GroundTruth>,
}

/// A running service.
pub struct ServiceHandle {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Result<ServiceOutput, NodeError>>,
}

impl ServiceHandle {
    /// Asks the loop to finish after its current tick.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }
    /// Waits for the loop to finish; returns the final rig, the report and the kept truth.
    pub fn join(self) -> Result<ServiceOutput, NodeError> {
        self.thread.join().map_err(|_| NodeError::Zenoh("the rig loop panicked".into()))?
    }
}

/// Counts and the loop's progress, shared between the command callback and the loop.
struct Shared {
    /// The newest sample the loop has published: commands may only answer it or older ones.
    published: AtomicU64,
    /// The current epoch (see `Header.epoch`): answers from another epoch are stale.
    epoch: AtomicU64,
    rejected: AtomicU64,
    foreign: AtomicU64,
    stale: AtomicU64,
    unpublished: AtomicU64,
    /// Answers that found the loop's queue full.
    dropped: AtomicU64,
}

/// A request the loop must act on, with the query to answer.
enum Request {
    Fault(pb::FaultRequest, Query),
    Control(pb::RigControl, Query),
}

/// What the outbox publishes.
enum Out {
    Truth(Vec<u8>),
    Thermocouple(Vec<u8>),
    Status(Vec<u8>),
    Event(Vec<u8>),
    Reply(Query, Vec<u8>),
}

/// Starts the rig built from `params` and `cfg` on `session`. Returns once every subscriber,
/// queryable and token is declared; the loop runs on its own thread.
pub fn start(
    params: RigParams,
    cfg: RigConfig,
    session: &zenoh::Session,
    opts: ServiceOptions,
) -> Result<ServiceHandle, NodeError> {
    let keys = RigKeys::new(&opts.rig_id)?;
    super::keys::check_id(&opts.controller_id)?;
    if !(opts.speed.is_finite() && opts.speed > 0.0) {
        return Err(NodeError::Speed(opts.speed));
    }
    let rig = new_rig(&params, &cfg, &opts)?;
    let limit = cfg.amb.radial.max_coil_current_a.max(cfg.amb.axial.max_coil_current_a);
    let clock = RealClock::new();

    let shared = Arc::new(Shared {
        published: AtomicU64::new(0),
        epoch: AtomicU64::new(0),
        rejected: AtomicU64::new(0),
        foreign: AtomicU64::new(0),
        stale: AtomicU64::new(0),
        unpublished: AtomicU64::new(0),
        dropped: AtomicU64::new(0),
    });
    // Answers: bounded, so a flood costs the loop nothing but a full queue (counted).
    let (ans_tx, ans_rx) = mpsc::sync_channel::<Answer>(256);
    let cmd_sub = {
        let shared = shared.clone();
        let id = opts.controller_id.clone();
        session
            .declare_subscriber(keys.command())
            .callback(move |sample| {
                on_command(&shared, &ans_tx, &clock, &id, &sample.payload().to_bytes(), limit)
            })
            .wait()
            .map_err(z)?
    };

    // Requests: bounded, so a flood of queries costs the loop nothing but a full queue.
    let (req_tx, req_rx) = mpsc::sync_channel::<Request>(64);
    let rejected_req = Arc::new(AtomicU64::new(0));
    let fault_q = request_queryable(session, keys.fault(), req_tx.clone(), rejected_req.clone(), |b, q| {
        match pb::FaultRequest::from_wire(b) {
            Ok(r) if r.action.is_some() => Ok(Request::Fault(r, q)),
            _ => Err(Box::new((
                q,
                pb::FaultReply { error: "not a FaultRequest with an action".into(), ..Default::default() }
                    .to_wire(),
            ))),
        }
    })?;
    let control_q = request_queryable(session, keys.control(), req_tx, rejected_req.clone(), |b, q| {
        match pb::RigControl::from_wire(b) {
            Ok(r) if r.action.is_some() => Ok(Request::Control(r, q)),
            _ => Err(Box::new((
                q,
                pb::ControlReply { error: "not a RigControl with an action".into(), ..Default::default() }
                    .to_wire(),
            ))),
        }
    })?;
    let description = describe(&opts.rig_id, &params, &cfg).to_wire();
    let describe_q = {
        let key = keys.describe();
        session
            .declare_queryable(keys.describe())
            .callback(move |q| {
                let _ = q.reply(&key, description.clone()).wait();
            })
            .wait()
            .map_err(z)?
    };
    let alive = session.liveliness().declare_token(keys.alive_rig()).wait().map_err(z)?;
    // Real time: a late sample is worthless and the loop must never block on the network, so
    // congestion drops. The other modes are about completeness and reproducibility (a soak's
    // detector must see every sample): there congestion blocks.
    let congestion =
        if opts.mode == LoopMode::Realtime { CongestionControl::Drop } else { CongestionControl::Block };
    let fast = session
        .declare_publisher(keys.fast_sample())
        .priority(Priority::RealTime)
        .congestion_control(congestion)
        .express(true)
        .wait()
        .map_err(z)?;

    let (out_tx, out_rx) = mpsc::sync_channel::<Out>(4096);
    let outbox = {
        let session = session.clone();
        let keys = keys.clone();
        std::thread::Builder::new()
            .name("rig-outbox".into())
            .spawn(move || outbox(session, keys, out_rx))
            .map_err(|e| NodeError::Zenoh(format!("spawning the outbox: {e}")))?
    };

    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let thread = std::thread::Builder::new()
        .name("rig-loop".into())
        .spawn(move || {
            let warnings = apply_rt(&opts.rt);
            let mut run = RunOptions::new(opts.mode, cfg.tick_rate_hz);
            run.ticks = opts.ticks;
            run.speed = opts.speed;
            run.lockstep_timeout_ns = opts.lockstep_timeout.as_nanos() as u64;
            run.arm_timeout_ns = opts.arm_timeout.as_nanos() as u64;
            run.resend_ns = RESEND.as_nanos() as u64;
            run.status_every_ticks = opts.status_every_ticks;
            let mut port = ZenohPort {
                expected: format!("controller `{}` (commands on {})", opts.controller_id, keys.command()),
                params,
                cfg,
                opts,
                clock,
                shared,
                answers: ans_rx,
                req_rx,
                out_tx,
                rejected_req,
                stop: stop2,
                fast,
                buf: Vec::with_capacity(512),
                dropped: 0,
                events_sent: 0,
                truth: Vec::new(),
                pause_at: None,
                epoch: 0,
                fault_requests: 0,
                control_requests: 0,
            };
            let mut rig = rig;
            let r = runner::run(&mut rig, &mut port, &clock, run);
            // A physics error keeps its report: the caller writes it, then ends with the error.
            let (r, physics_error) = match r {
                Err(LoopError::Physics { error, report }) => (Ok(*report), Some(error.to_string())),
                other => (other, None),
            };
            let report = r.map(|rr| port.report(&rig, rr, warnings));
            // Dropping the sender ends the outbox once it has sent what is queued.
            let ZenohPort { out_tx, truth, .. } = port;
            drop(out_tx);
            let _ = outbox.join();
            drop((cmd_sub, fault_q, control_q, describe_q, alive));
            Ok(ServiceOutput { rig, report: report?, physics_error, truth })
        })
        .map_err(|e| NodeError::Zenoh(format!("spawning the rig loop: {e}")))?;
    Ok(ServiceHandle { stop, thread })
}

fn z<E: std::fmt::Display>(e: E) -> NodeError {
    NodeError::Zenoh(e.to_string())
}

/// What a request queryable makes of a query: the request for the loop, or the refusal to reply.
/// (A refusal is rare, and boxed: a query is large.)
type ParseRequest = fn(&[u8], Query) -> Result<Request, Box<(Query, Vec<u8>)>>;

/// A queryable on `key` whose well-formed queries go to the loop; a malformed one is counted and
/// refused at once, from zenoh's thread.
fn request_queryable(
    session: &zenoh::Session,
    key: String,
    tx: SyncSender<Request>,
    rejected: Arc<AtomicU64>,
    parse: ParseRequest,
) -> Result<zenoh::query::Queryable<()>, NodeError> {
    session
        .declare_queryable(key.clone())
        .callback(move |q| {
            let bytes = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            match parse(&bytes, q) {
                Ok(r) => forward(&tx, r, &key, &rejected),
                Err(refused) => {
                    let (q, refusal) = *refused;
                    rejected.fetch_add(1, Ordering::Relaxed);
                    let _ = q.reply(&key, refusal).wait();
                }
            }
        })
        .wait()
        .map_err(z)
}

/// Hands a request to the loop, or refuses it at once when the loop's queue is full.
fn forward(tx: &SyncSender<Request>, r: Request, key: &str, rejected: &AtomicU64) {
    if let Err(TrySendError::Full(r) | TrySendError::Disconnected(r)) = tx.try_send(r) {
        rejected.fetch_add(1, Ordering::Relaxed);
        let (q, bytes) = match r {
            Request::Fault(_, q) => (
                q,
                pb::FaultReply { error: "rig busy: request queue full".into(), ..Default::default() }
                    .to_wire(),
            ),
            Request::Control(_, q) => (
                q,
                pb::ControlReply { error: "rig busy: request queue full".into(), ..Default::default() }
                    .to_wire(),
            ),
        };
        let _ = q.reply(key, bytes).wait();
    }
}

/// The command callback: decode and check (sender, epoch, a published sample), stamp the arrival
/// and hand the answer to the loop, which judges whether it is on time.
fn on_command(
    shared: &Shared,
    tx: &SyncSender<Answer>,
    clock: &RealClock,
    id: &str,
    bytes: &[u8],
    limit: f64,
) {
    let arrived_ns = clock.now_ns();
    let Ok(d) = codec::decode_command_from(bytes, limit) else {
        shared.rejected.fetch_add(1, Ordering::Relaxed);
        return;
    };
    if d.controller_id != id {
        shared.foreign.fetch_add(1, Ordering::Relaxed);
        return;
    }
    if d.epoch != shared.epoch.load(Ordering::Acquire) {
        shared.stale.fetch_add(1, Ordering::Relaxed);
        return;
    }
    if d.tick > shared.published.load(Ordering::Acquire) {
        // Answers a sample never sent: forged or confused.
        shared.unpublished.fetch_add(1, Ordering::Relaxed);
        return;
    }
    let a = Answer { tick: d.tick, epoch: d.epoch, command: d.command, arrived_ns };
    if tx.try_send(a).is_err() {
        shared.dropped.fetch_add(1, Ordering::Relaxed);
    }
}

fn outbox(session: zenoh::Session, keys: RigKeys, rx: Receiver<Out>) {
    let publisher = |key: String, priority| {
        session
            .declare_publisher(key)
            .priority(priority)
            .congestion_control(CongestionControl::Block)
            .express(false)
            .wait()
    };
    let (Ok(truth), Ok(thermo), Ok(status), Ok(event)) = (
        publisher(keys.truth(), Priority::Data),
        publisher(keys.thermocouple(), Priority::Data),
        publisher(keys.status(), Priority::DataHigh),
        publisher(keys.event(), Priority::DataHigh),
    ) else {
        tracing::error!("the outbox could not declare its publishers");
        return;
    };
    let (fault_key, control_key) = (keys.fault(), keys.control());
    for m in rx {
        let r = match m {
            Out::Truth(b) => truth.put(b).wait(),
            Out::Thermocouple(b) => thermo.put(b).wait(),
            Out::Status(b) => status.put(b).wait(),
            Out::Event(b) => event.put(b).wait(),
            Out::Reply(q, b) => {
                let key = if q.key_expr().as_str() == fault_key.as_str() { &fault_key } else { &control_key };
                q.reply(key, b).wait()
            }
        };
        if let Err(e) = r {
            tracing::warn!("outbox: {e}");
        }
    }
}

/// The loop's side of the network (on the loop thread only): it moves samples out and answers
/// in, serves requests between ticks and publishes the slower outputs.
struct ZenohPort {
    expected: String,
    params: RigParams,
    cfg: RigConfig,
    opts: ServiceOptions,
    clock: RealClock,
    shared: Arc<Shared>,
    answers: Receiver<Answer>,
    req_rx: Receiver<Request>,
    out_tx: SyncSender<Out>,
    rejected_req: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    fast: zenoh::pubsub::Publisher<'static>,
    buf: Vec<u8>,
    dropped: u64,
    events_sent: usize,
    truth: Vec<GroundTruth>,
    /// Pause once the rig reaches this tick (a soak episode's end).
    pause_at: Option<u64>,
    epoch: u64,
    fault_requests: u64,
    control_requests: u64,
}

fn new_rig(params: &RigParams, cfg: &RigConfig, opts: &ServiceOptions) -> Result<Rig, NodeError> {
    let mut rig = Rig::new(params.clone(), cfg.clone())?;
    if let Some(t) = opts.run_end_s {
        rig.set_run_end(t);
    }
    for &(f, at) in &opts.faults {
        rig.inject(f, at);
    }
    Ok(rig)
}

/// Applies the real-time options to the calling thread; returns what could not be applied.
pub fn apply_rt(rt: &RtOptions) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(cpu) = rt.cpu {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays inside it for
        // cpu < CPU_SETSIZE, which is checked.
        let ok = cpu < libc::CPU_SETSIZE as usize
            && unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            };
        if !ok {
            warnings
                .push(format!("--cpu {cpu}: could not pin the loop ({})", std::io::Error::last_os_error()));
        }
    }
    if let Some(prio) = rt.fifo_priority {
        let param = libc::sched_param { sched_priority: prio };
        // SAFETY: pthread_self is always valid; param is a valid sched_param.
        let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc != 0 {
            warnings.push(format!(
                "--fifo-priority {prio}: SCHED_FIFO not permitted ({})",
                std::io::Error::from_raw_os_error(rc)
            ));
        }
    }
    if rt.lock_memory {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!("--lock-memory: mlockall failed ({})", std::io::Error::last_os_error()));
        }
    }
    for w in &warnings {
        tracing::warn!("{w}");
    }
    warnings
}

fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

impl ZenohPort {
    fn send(&mut self, m: Out) {
        if self.out_tx.try_send(m).is_err() {
            self.dropped += 1;
        }
    }

    fn header(&self, tick: u64, time_s: f64) -> Option<pb::Header> {
        Some(pb::Header {
            rig_id: self.opts.rig_id.clone(),
            tick,
            sim_time_s: time_s,
            wall_time_unix_ns: wall_ns(),
            epoch: self.epoch,
        })
    }

    /// Truth (decimated), due thermocouples and new events.
    fn slow_outputs(&mut self, rig: &mut Rig, tick: u64) {
        let t = rig.time_s();
        if tick % self.cfg.ground_truth_decimation.max(1) as u64 == 0 {
            let g = rig.ground_truth();
            let ids = rig.active_fault_ids().collect();
            let m = codec::ground_truth(self.header(tick, t), &g, ids);
            if self.opts.keep_truth {
                self.truth.push(g);
            }
            self.send(Out::Truth(m.to_wire()));
        }
        let due = rig.sample_due_thermocouples(t);
        if due.iter().any(Option::is_some) {
            let m = pb::ThermocoupleSample {
                header: self.header(tick, t),
                temperature_c: due.iter().map(|r| r.map_or(f64::NAN, |r| r.temp_c)).collect(),
                valid: due.iter().map(|r| r.is_some_and(|r| r.valid)).collect(),
            };
            self.send(Out::Thermocouple(m.to_wire()));
        }
        self.events(rig, tick);
    }

    /// The rig's events not yet published.
    fn events(&mut self, rig: &Rig, tick: u64) {
        while self.events_sent < rig.events.len() {
            let e = rig.events[self.events_sent].clone();
            self.events_sent += 1;
            let json = serde_json::to_value(&e).unwrap_or_default();
            let kind = json.get("event").and_then(|k| k.as_str()).unwrap_or("unknown").to_string();
            let m =
                pb::RigEvent { header: self.header(tick, rig.time_s()), kind, detail_json: json.to_string() };
            self.send(Out::Event(m.to_wire()));
        }
    }

    /// Refusals counted on both sides of the command queue: (rejected messages, foreign, stale,
    /// unpublished, dropped).
    fn counts(&self, st: &LoopStatus) -> [u64; 5] {
        let sh = &self.shared;
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        [
            load(&sh.rejected) + load(&self.rejected_req),
            load(&sh.foreign),
            st.stale_commands + load(&sh.stale),
            st.unpublished_commands + load(&sh.unpublished),
            self.dropped + load(&sh.dropped),
        ]
    }

    /// The final report: the loop's counts and timings, the port's, and the rig's outcome.
    fn report(&self, rig: &Rig, rr: runner::RunReport, warnings: Vec<String>) -> ServiceReport {
        let st = &rr.status;
        let [rejected, foreign, stale, unpublished, dropped] = self.counts(st);
        let [top, bottom] = rig.levitated_max_orbit_m().map(|m| m * 1e6);
        ServiceReport {
            mode: st.mode.clone(),
            tick_rate_hz: self.cfg.tick_rate_hz,
            command_delay_ticks: st.command_delay_ticks,
            valid: st.valid,
            invalid_reason: st.invalid_reason.clone(),
            ticks: st.ticks,
            wall_time_s: st.wall_s,
            achieved_rate_hz: rr.achieved_rate_hz,
            realtime_factor: rr.realtime_factor,
            overruns: st.overruns,
            overruns_rig: st.overruns_rig,
            overruns_machine: st.overruns_machine,
            max_overrun_streak: st.max_overrun_streak,
            max_lag_us: st.max_lag_us,
            tet_wall: rr.tet_wall,
            tet_cpu: rr.tet_cpu,
            tet_cpu_physics: rr.tet_cpu_physics,
            tet_cpu_io: rr.tet_cpu_io,
            round_trip: rr.round_trip,
            controller_wait: rr.controller_wait,
            controller_wait_s: st.controller_wait_s,
            controller_share_p50_pct: rr.controller_share_p50_pct,
            controller_share_p99_pct: rr.controller_share_p99_pct,
            commands_due: st.commands_due,
            commands_on_time: st.commands_on_time,
            commands_waited: st.commands_waited,
            late_commands: st.late_commands,
            max_late_streak: st.max_late_streak,
            late_streaks: rr.late_streaks.clone(),
            late_arrivals: st.late_arrivals,
            missed_commands: st.late_commands,
            last_answered_tick: st.last_answered_tick,
            armings: st.armings,
            rejected_messages: rejected,
            rejected_commands: rig.rejected_commands(),
            foreign_commands: foreign,
            duplicate_commands: st.duplicate_commands,
            stale_commands: stale,
            unpublished_commands: unpublished,
            dropped_outputs: dropped,
            fault_requests: self.fault_requests,
            control_requests: self.control_requests,
            watchdog_events: rig.events.iter().filter(|e| matches!(e, RigEvent::Watchdog { .. })).count()
                as u64,
            first_contact_s: rig.first_contact_s(),
            bearing_failed_at_s: rig.bearing_failed_at_s(),
            levitated_max_orbit_um: Orbit { top, bottom },
            tet_p50_us: rr.tet_wall.p50_us,
            tet_p99_us: rr.tet_wall.p99_us,
            tet_max_us: rr.tet_wall.max_us,
            warnings,
        }
    }

    /// Replaces the rig with a fresh one built from `cfg`: a new epoch, nothing carried over.
    fn reset(&mut self, rig: &mut Rig, ctl: &mut LoopControl, cfg: &RigConfig) -> Result<(), NodeError> {
        *rig = new_rig(&self.params, cfg, &self.opts)?;
        self.events_sent = 0;
        ctl.new_epoch();
        self.epoch = ctl.epoch();
        self.shared.published.store(0, Ordering::Release);
        self.shared.epoch.store(self.epoch, Ordering::Release);
        // Answers of the old epoch still queued are stale.
        while self.answers.try_recv().is_ok() {
            self.shared.stale.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    }

    /// The configuration a `ResetTo` asks for, or why it cannot be had.
    fn reset_config(&self, r: &pb::ResetTo) -> Result<RigConfig, String> {
        let mut cfg = self.cfg.clone();
        match r.start.as_deref() {
            None => {}
            Some("levitated") => cfg.start = crate::rig::StartState::Levitated,
            Some("resting") => cfg.start = crate::rig::StartState::Resting,
            Some(other) => return Err(format!("reset_to.start = `{other}`: expected levitated or resting")),
        }
        if let Some(v) = r.speed_rev_per_min {
            if !(v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v)) {
                return Err(format!(
                    "reset_to.speed_rev_per_min = {v}: must be within 0..={MAX_SET_SPEED_RPM}"
                ));
            }
            cfg.motor.set_speed_rev_per_min = v;
        }
        if let Some(s) = r.seed {
            cfg.seed = s;
        }
        cfg.validate().map_err(|e| e.to_string())?;
        Ok(cfg)
    }

    fn handle(&mut self, rig: &mut Rig, ctl: &mut LoopControl, r: Request) -> Result<(), NodeError> {
        match r {
            Request::Fault(req, q) => {
                self.fault_requests += 1;
                let reply = fault_request(rig, req, &self.rejected_req);
                self.send(Out::Reply(q, reply.to_wire()));
            }
            Request::Control(req, q) => {
                self.control_requests += 1;
                let mut reply = pb::ControlReply::default();
                use pb::rig_control::Action;
                match req.action {
                    Some(Action::Reset(true)) => {
                        let cfg = self.cfg.clone();
                        if let Err(e) = self.reset(rig, ctl, &cfg) {
                            reply.error = format!("reset: {e}");
                        }
                    }
                    Some(Action::ResetTo(r)) => {
                        let faults: Result<Vec<_>, _> =
                            r.fault_specs.iter().map(|s| faults::parse_fault(s)).collect();
                        match (self.reset_config(&r), faults) {
                            (Ok(cfg), Ok(faults)) => match self.reset(rig, ctl, &cfg) {
                                Ok(()) => {
                                    for (f, at) in faults {
                                        rig.inject(f, at);
                                    }
                                    ctl.paused = false;
                                    self.pause_at = (r.run_ticks > 0).then_some(r.run_ticks);
                                }
                                Err(e) => reply.error = format!("reset: {e}"),
                            },
                            (Err(e), _) => reply.error = e,
                            (_, Err(e)) => reply.error = format!("reset_to.fault_specs: {e}"),
                        }
                    }
                    Some(Action::Pause(true)) => ctl.paused = true,
                    Some(Action::Resume(true)) => ctl.paused = false,
                    Some(Action::SetSpeedRevPerMin(v)) => {
                        if v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v) {
                            rig.set_motor_speed(v);
                        } else {
                            reply.error = format!(
                                "set_speed_rev_per_min = {v}: must be within 0..={MAX_SET_SPEED_RPM} rev/min"
                            );
                        }
                    }
                    Some(Action::Query(_)) => {}
                    _ => reply.error = "a control action must be `true` (reset, pause, resume)".into(),
                }
                if !reply.error.is_empty() {
                    self.rejected_req.fetch_add(1, Ordering::Relaxed);
                }
                reply.paused = ctl.paused;
                reply.set_speed_rev_per_min = rig.set_speed_rev_per_min();
                reply.tick = rig.ticks();
                reply.state_digest = rig.state_digest();
                reply.epoch = self.epoch;
                self.send(Out::Reply(q, reply.to_wire()));
            }
        }
        Ok(())
    }
}

impl Port for ZenohPort {
    fn expected(&self) -> String {
        self.expected.clone()
    }

    fn send_sample(&mut self, obs: &Observation, epoch: u64, _repeat: bool) {
        let mut sample = codec::fast_sample(&self.opts.rig_id, wall_ns(), obs, obs.keyphasor);
        if let Some(h) = sample.header.as_mut() {
            h.epoch = epoch;
        }
        codec::encode_into(&sample, &mut self.buf);
        // Published before it goes out: its answer may come back before `put` returns.
        self.shared.published.fetch_max(obs.tick, Ordering::AcqRel);
        let _ = self.fast.put(self.buf.clone()).wait();
    }

    fn next_answer(&mut self, until_ns: u64) -> Option<Answer> {
        loop {
            match self.answers.try_recv() {
                Ok(a) => return Some(a),
                Err(TryRecvError::Disconnected) => {
                    self.clock.sleep_until_ns(until_ns);
                    return None;
                }
                Err(TryRecvError::Empty) => {}
            }
            let now = self.clock.now_ns();
            if now >= until_ns {
                return None;
            }
            // The OS wait while more than its wake-up slack remains (an answer ends it at once),
            // then yielding to the deadline.
            let left = until_ns - now;
            let slack = self.opts.poll_slack.as_nanos() as u64;
            if left > slack {
                match self.answers.recv_timeout(Duration::from_nanos(left - slack)) {
                    Ok(a) => return Some(a),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => {
                        self.clock.sleep_until_ns(until_ns);
                        return None;
                    }
                }
            } else {
                std::thread::yield_now();
            }
        }
    }

    fn between_ticks(
        &mut self,
        rig: &mut Rig,
        ctl: &mut LoopControl,
        _status: &LoopStatus,
    ) -> Result<(), LoopError> {
        if self.stop.load(Ordering::Relaxed) {
            ctl.stop = true;
        }
        // Requests take effect at the next tick's start.
        while let Ok(r) = self.req_rx.try_recv() {
            self.handle(rig, ctl, r).map_err(|e| LoopError::Port(e.to_string()))?;
        }
        // Events of the arming and of requests, published while no tick runs too.
        self.events(rig, rig.ticks());
        Ok(())
    }

    fn after_tick(&mut self, rig: &mut Rig, ctl: &mut LoopControl, _status: &LoopStatus) {
        let tick = rig.ticks();
        self.slow_outputs(rig, tick);
        if self.pause_at.is_some_and(|n| tick >= n) {
            ctl.paused = true;
            self.pause_at = None;
            // Announced, so a soak runner waits on the event instead of polling.
            let m = pb::RigEvent {
                header: self.header(tick, rig.time_s()),
                kind: "paused".into(),
                detail_json: serde_json::json!({ "tick": tick, "epoch": self.epoch }).to_string(),
            };
            self.send(Out::Event(m.to_wire()));
        }
    }

    fn status(&mut self, rig: &Rig, st: &LoopStatus, w: &Window) {
        let [wall, cpu, rtt] = [&w.tet_wall, &w.tet_cpu, &w.round_trip].map(Percentiles::of);
        let [rejected, foreign, stale, _, dropped] = self.counts(st);
        let m = pb::RigStatus {
            header: self.header(rig.ticks(), rig.time_s()),
            overruns: st.overruns,
            tet_p50_us: wall.p50_us,
            tet_p99_us: wall.p99_us,
            tet_max_us: wall.max_us,
            round_trip_p50_us: rtt.p50_us,
            round_trip_p99_us: rtt.p99_us,
            rejected_messages: rejected,
            rejected_commands: rig.rejected_commands(),
            watchdog_fired: rig.watchdog_fired(),
            active_fault_ids: rig.active_fault_ids().collect(),
            overruns_rig: st.overruns_rig,
            overruns_machine: st.overruns_machine,
            achieved_rate_hz: w.rate_hz(),
            round_trip_p999_us: rtt.p999_us,
            round_trip_max_us: rtt.max_us,
            tet_cpu_p50_us: cpu.p50_us,
            tet_cpu_p99_us: cpu.p99_us,
            missed_commands: st.late_commands,
            duplicate_commands: st.duplicate_commands,
            stale_commands: stale,
            dropped_outputs: dropped,
            paused: st.paused,
            mode: st.mode.clone(),
            armed: st.armed,
            valid: st.valid,
            invalid_reason: st.invalid_reason.clone().unwrap_or_default(),
            command_delay_ticks: st.command_delay_ticks,
            late_commands: st.late_commands,
            realtime_factor: st.realtime_factor(),
            foreign_commands: foreign,
        };
        self.send(Out::Status(m.to_wire()));
    }
}

/// Acts on a fault request; the reply carries the acknowledgement and the fault table.
fn fault_request(rig: &mut Rig, req: pb::FaultRequest, rejected: &AtomicU64) -> pb::FaultReply {
    use pb::fault_request::Action;
    let mut reply = pb::FaultReply::default();
    match req.action {
        Some(Action::Inject(i)) => match faults::parse_fault(&i.spec) {
            Ok((fault, spec_at)) => match i.at_s.or(spec_at) {
                Some(t) if !t.is_finite() || t < 0.0 => {
                    reply.error = format!("at_s = {t}: must be a finite time ≥ 0 [s]")
                }
                at => reply.acknowledged_id = rig.inject(fault, at),
            },
            Err(e) => reply.error = e.to_string(),
        },
        Some(Action::Clear(id)) => {
            if !rig.clear_fault(id) {
                reply.error = format!("no active or scheduled fault with id {id}");
            }
        }
        Some(Action::ClearAll(_)) => rig.clear_all_faults(),
        Some(Action::List(_)) | None => {}
    }
    if !reply.error.is_empty() {
        rejected.fetch_add(1, Ordering::Relaxed);
    }
    reply.faults = rig
        .faults
        .list()
        .iter()
        .map(|e| pb::FaultEntry {
            id: e.id,
            fault_json: serde_json::to_string(&e.fault).unwrap_or_default(),
            at_s: e.at_s,
            state: match e.state {
                FaultState::Scheduled => "scheduled",
                FaultState::Active => "active",
                FaultState::Cleared => "cleared",
            }
            .into(),
        })
        .collect();
    reply
}

pub use crate::rig::state_digest;

/// Highest spin-motor set speed a control request may ask for [rev/min]: 50% above the rig's
/// 40,000 rev/min design speed, beyond which a real rig's overspeed trip would act.
pub const MAX_SET_SPEED_RPM: f64 = 60_000.0;

/// The rig's self-description.
pub fn describe(rig_id: &str, params: &RigParams, cfg: &RigConfig) -> pb::RigDescription {
    let config_toml = match (toml::to_string(params), toml::to_string(cfg)) {
        (Ok(p), Ok(r)) => format!("{p}\n[rig]\n{}", r.replace("\n[", "\n[rig.")),
        (Err(e), _) | (_, Err(e)) => format!("# the configuration could not be serialised: {e}"),
    };
    let s = &cfg.sensors;
    let signals = Channel::ALL
        .iter()
        .map(|&c| {
            let (unit, sensitivity, description) = match c {
                Channel::Probe(p) => {
                    let pp = if p.index() == 4 { &s.axial_probe } else { &s.radial_probe };
                    ("V", pp.sensitivity_v_per_m, "proximity probe output; V per m of rotor displacement")
                }
                Channel::Coil(_) => (
                    "A",
                    s.coil_current.sensitivity_v_per_a,
                    "coil current as the DAQ converts it; V per A of the monitor",
                ),
                Channel::Thermocouple(_) => ("degC", 0.0, "thermocouple reading"),
                Channel::Speed => ("rev/min", 0.0, "rotor speed"),
            };
            pb::Signal {
                name: c.name().into(),
                unit: unit.into(),
                sensitivity,
                description: description.into(),
            }
        })
        .collect();
    pb::RigDescription {
        rig_id: rig_id.into(),
        tick_rate_hz: cfg.tick_rate_hz,
        config_toml,
        signals,
        file_descriptor_set: super::FILE_DESCRIPTOR_SET.to_vec(),
        // One catcher geometry serves both bearings (Table 3).
        catcher_clearance_um: vec![params.catcher.radial_clearance_m * 1e6; 2],
    }
}
