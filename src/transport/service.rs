//! The rig as a zenoh participant: the tick loop on its own OS thread, every stream of the
//! contract, fault injection and rig control as queries, and the description queryable.
//!
//! Threads and queues (the loop never waits on the network inside a tick):
//! - **rig-loop** (spawned here, optionally pinned, `SCHED_FIFO`, memory locked) owns the rig.
//!   It publishes the fast sample itself (express, real-time priority; in real time congestion
//!   *drops*: a late sample is worthless and must never block the loop; in lockstep and free
//!   runs it blocks, so every sample reaches every subscriber) and hands every slower message to the
//!   outbox through a bounded queue with `try_send` — a full queue drops and counts, it never
//!   waits.
//! - **rig-outbox** publishes truth, thermocouples, status and events (data priority, not
//!   express, congestion *block*: throughput and completeness matter there, and zenoh batches
//!   them) and sends the replies to fault and control queries.
//! - zenoh's own threads run the callbacks: commands are decoded and checked there and land in a
//!   latest-value slot; fault and control queries land in a bounded queue the loop drains at the
//!   start of each tick; the description is answered from bytes built once.
//!
//! Modes: `realtime` paces ticks on the monotonic clock (a hybrid sleep, then yielding spin to
//! the deadline) and takes whatever fresh command has arrived; each overrun is attributed to the
//! rig (its thread CPU time for the tick exceeded the period) or to the machine (it did not);
//! after an overrun the next deadline realigns to now. `lockstep` waits up to `command_wait`
//! for the command answering each tick (re-sending the sample while it waits); `free` neither
//! paces nor waits.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use prost::Message;
use serde::Serialize;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::Wait;

use super::node::{NodeError, RESEND};
use super::{codec, keys::RigKeys, pb};
use crate::model::flywheel::ix;
use crate::model::params::RigParams;
use crate::rig::controller::Command;
use crate::rig::faults::{self, FaultState};
use crate::rig::sensors::Channel;
use crate::rig::{GroundTruth, LoopMode, Rig, RigConfig, RigError, RigEvent};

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
    /// Lockstep: how long a tick waits for its command before running without one.
    pub command_wait: Duration,
    /// Lockstep: the same before the first command ever arrived (a controller takes a moment to
    /// find the rig).
    pub startup_wait: Duration,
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
            command_wait: Duration::from_secs(2),
            startup_wait: Duration::from_secs(30),
            // 10 status messages a second.
            status_every_ticks: (tick_rate_hz / 10.0).round().max(1.0) as u64,
            rt: RtOptions::default(),
            faults: Vec::new(),
            run_end_s: None,
            keep_truth: false,
        }
    }
}

/// Percentiles of one timing [µs].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl Percentiles {
    fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            count: h.len(),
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
    pub ticks: u64,
    pub wall_time_s: f64,
    pub achieved_rate_hz: f64,
    pub overruns: u64,
    pub overruns_rig: u64,
    pub overruns_machine: u64,
    /// Task execution time per tick: wall time and the loop thread's CPU time.
    pub tet_wall: Percentiles,
    pub tet_cpu: Percentiles,
    /// The loop thread's CPU time per tick split in two: the rig's tick (physics, sensors,
    /// faults) and the rest (encoding and publishing the sample, the slow outputs, statistics).
    pub tet_cpu_physics: Percentiles,
    pub tet_cpu_io: Percentiles,
    /// Sample published → answering command received.
    pub round_trip: Percentiles,
    /// Ticks run without a fresh command.
    pub missed_commands: u64,
    pub last_answered_tick: u64,
    /// Messages that did not decode or failed the checks (commands, fault and control requests).
    pub rejected_messages: u64,
    /// Commands refused by the rig itself (see the rig's checks).
    pub rejected_commands: u64,
    pub duplicate_commands: u64,
    pub stale_commands: u64,
    pub dropped_outputs: u64,
    pub fault_requests: u64,
    pub control_requests: u64,
    pub watchdog_events: u64,
    pub first_contact_s: Option<f64>,
    pub bearing_failed_at_s: Option<f64>,
    /// Largest healthy orbit at the top and bottom catcher planes [µm].
    pub levitated_max_orbit_um: Orbit,
    /// Wall-clock task execution time per tick [µs] (the rig issue's `rig.json` keys; the full
    /// percentiles are in `tet_wall`).
    pub tet_p50_us: f64,
    pub tet_p99_us: f64,
    pub tet_max_us: f64,
    /// Real-time settings that could not be applied.
    pub warnings: Vec<String>,
}

/// What a finished service hands back.
pub struct ServiceOutput {
    pub rig: Rig,
    pub report: ServiceReport,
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

/// The last command that arrived and when.
struct Latest {
    tick: u64,
    command: Command,
    arrived: Instant,
}

/// Shared between the command callback and the loop.
struct CommandSlot {
    latest: Mutex<Option<Latest>>,
    arrived: Condvar,
    /// The newest tick the loop has published: commands may only answer it or older ones.
    published: AtomicU64,
    /// The current epoch (see `Header.epoch`): answers from another epoch are stale.
    epoch: AtomicU64,
    rejected: AtomicU64,
    duplicates: AtomicU64,
    stale: AtomicU64,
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
    let rig = new_rig(&params, &cfg, &opts)?;
    let limit = cfg.amb.radial.max_coil_current_a.max(cfg.amb.axial.max_coil_current_a);

    let slot = Arc::new(CommandSlot {
        latest: Mutex::new(None),
        arrived: Condvar::new(),
        published: AtomicU64::new(0),
        epoch: AtomicU64::new(0),
        rejected: AtomicU64::new(0),
        duplicates: AtomicU64::new(0),
        stale: AtomicU64::new(0),
    });
    let s2 = slot.clone();
    let cmd_sub = session
        .declare_subscriber(keys.command())
        .callback(move |sample| on_command(&s2, &sample.payload().to_bytes(), limit))
        .wait()
        .map_err(z)?;

    // Requests: bounded, so a flood of queries costs the loop nothing but a full queue.
    let (req_tx, req_rx) = mpsc::sync_channel::<Request>(64);
    let rejected_req = Arc::new(AtomicU64::new(0));
    let fault_q = request_queryable(session, keys.fault(), req_tx.clone(), rejected_req.clone(), |b, q| {
        match pb::FaultRequest::decode(b) {
            Ok(r) if r.action.is_some() => Ok(Request::Fault(r, q)),
            _ => Err((
                q,
                pb::FaultReply { error: "not a FaultRequest with an action".into(), ..Default::default() }
                    .encode_to_vec(),
            )),
        }
    })?;
    let control_q = request_queryable(session, keys.control(), req_tx, rejected_req.clone(), |b, q| {
        match pb::RigControl::decode(b) {
            Ok(r) if r.action.is_some() => Ok(Request::Control(r, q)),
            _ => Err((
                q,
                pb::ControlReply { error: "not a RigControl with an action".into(), ..Default::default() }
                    .encode_to_vec(),
            )),
        }
    })?;
    let description = describe(&opts.rig_id, &params, &cfg).encode_to_vec();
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
    // congestion drops. Lockstep and free runs are about completeness and reproducibility (a
    // soak's detector must see every sample): there congestion blocks.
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
            let mut lp = Loop {
                rig,
                params,
                cfg,
                opts,
                slot,
                req_rx,
                out_tx,
                rejected_req,
                fast,
                buf: Vec::with_capacity(512),
                dropped: 0,
                events_sent: 0,
                report: ServiceReport::default(),
                truth: Vec::new(),
                used_tick: 0,
                paused: false,
                pause_at: None,
                epoch: 0,
            };
            let r = lp.run(&stop2);
            // Dropping the sender ends the outbox once it has sent what is queued.
            let Loop { rig, report, out_tx, truth, .. } = lp;
            drop(out_tx);
            let _ = outbox.join();
            drop((cmd_sub, fault_q, control_q, describe_q, alive));
            r.map(|()| ServiceOutput { rig, report, truth })
        })
        .map_err(|e| NodeError::Zenoh(format!("spawning the rig loop: {e}")))?;
    Ok(ServiceHandle { stop, thread })
}

fn z<E: std::fmt::Display>(e: E) -> NodeError {
    NodeError::Zenoh(e.to_string())
}

/// What a request queryable makes of a query: the request for the loop, or the refusal to reply.
type ParseRequest = fn(&[u8], Query) -> Result<Request, (Query, Vec<u8>)>;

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
                Err((q, refusal)) => {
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
                    .encode_to_vec(),
            ),
            Request::Control(_, q) => (
                q,
                pb::ControlReply { error: "rig busy: request queue full".into(), ..Default::default() }
                    .encode_to_vec(),
            ),
        };
        let _ = q.reply(key, bytes).wait();
    }
}

/// The command callback: decode, check, and keep only the first answer to the newest tick.
fn on_command(slot: &CommandSlot, bytes: &[u8], limit: f64) {
    let Ok((tick, epoch, command)) = codec::decode_command_with_epoch(bytes, limit) else {
        slot.rejected.fetch_add(1, Ordering::Relaxed);
        return;
    };
    if epoch != slot.epoch.load(Ordering::Acquire) || tick > slot.published.load(Ordering::Acquire) {
        // Answers a sample of another epoch, or one never sent: late, forged or confused.
        slot.stale.fetch_add(1, Ordering::Relaxed);
        return;
    }
    let Ok(mut g) = slot.latest.lock() else { return };
    match &*g {
        Some(l) if tick == l.tick => {
            slot.duplicates.fetch_add(1, Ordering::Relaxed);
        }
        Some(l) if tick < l.tick => {
            slot.stale.fetch_add(1, Ordering::Relaxed);
        }
        _ => {
            *g = Some(Latest { tick, command, arrived: Instant::now() });
            slot.arrived.notify_all();
        }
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

/// The loop's state (on the loop thread only).
struct Loop {
    rig: Rig,
    params: RigParams,
    cfg: RigConfig,
    opts: ServiceOptions,
    slot: Arc<CommandSlot>,
    req_rx: Receiver<Request>,
    out_tx: SyncSender<Out>,
    rejected_req: Arc<AtomicU64>,
    fast: zenoh::pubsub::Publisher<'static>,
    buf: Vec<u8>,
    dropped: u64,
    events_sent: usize,
    report: ServiceReport,
    truth: Vec<GroundTruth>,
    /// The tick of the last command taken (realtime and free modes).
    used_tick: u64,
    paused: bool,
    /// Pause once the rig reaches this tick (a soak episode's end).
    pause_at: Option<u64>,
    epoch: u64,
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

/// The calling thread's CPU time [ns].
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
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

fn histogram() -> Histogram<u64> {
    // 1 ns to 100 s at 3 significant digits; fixed bounds, so recording never allocates.
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid histogram bounds")
}

fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// Publish instants of recent ticks, for round trips.
const RING: usize = 4096;

impl Loop {
    fn run(&mut self, stop: &AtomicBool) -> Result<(), NodeError> {
        self.report.warnings = apply_rt(&self.opts.rt);
        let period = Duration::from_secs_f64(1.0 / self.cfg.tick_rate_hz);
        let period_ns = period.as_nanos() as u64;
        let mode = self.opts.mode;
        self.report.mode = mode_name(mode).into();
        self.report.tick_rate_hz = self.cfg.tick_rate_hz;
        let (mut tet_wall, mut tet_cpu, mut rtt) = (histogram(), histogram(), histogram());
        let (mut tet_physics, mut tet_io) = (histogram(), histogram());
        let (mut w_wall, mut w_cpu, mut w_rtt) = (histogram(), histogram(), histogram());
        let mut published_at = vec![Instant::now(); RING];
        let mut answer: Option<Command> = None;
        let start = Instant::now();
        let mut deadline = start + period;
        let (mut window_start, mut window_ticks) = (start, 0u64);
        let mut done = 0u64;
        let mut epoch_seen = self.epoch;
        while self.opts.ticks.is_none_or(|n| done < n) && !stop.load(Ordering::Relaxed) {
            // Requests first: they take effect at this tick's start.
            while let Ok(r) = self.req_rx.try_recv() {
                self.handle(r)?;
            }
            // A reset: the answer to the old rig's last tick must not drive the new one.
            if self.epoch != epoch_seen {
                answer = None;
                epoch_seen = self.epoch;
            }
            if self.paused {
                std::thread::sleep(Duration::from_millis(1));
                deadline = Instant::now() + period;
                continue;
            }
            let t_start = Instant::now();
            let cpu_start = thread_cpu_ns();
            // The command: lockstep already holds the answer to the last tick; otherwise take
            // whatever fresh answer has arrived.
            if mode != LoopMode::Lockstep {
                answer = None;
                if let Ok(g) = self.slot.latest.lock() {
                    if let Some(l) = g.as_ref().filter(|l| l.tick > self.used_tick) {
                        answer = Some(l.command);
                        self.used_tick = l.tick;
                        let sent = published_at[(l.tick as usize) % RING];
                        let d = l.arrived.saturating_duration_since(sent).as_nanos() as u64;
                        let _ = rtt.record(d.max(1));
                        let _ = w_rtt.record(d.max(1));
                        self.report.last_answered_tick = l.tick;
                    }
                }
                if answer.is_none() && self.rig.ticks() > 0 {
                    self.report.missed_commands += 1;
                }
            }
            let phi0 = self.rig.integrator.y[ix::PHR];
            let t0 = self.rig.time_s();
            let obs = *self.rig.tick(answer.as_ref())?;
            let cpu_physics = thread_cpu_ns().saturating_sub(cpu_start);
            let key =
                self.rig.sensors.keyphasor(phi0, self.rig.integrator.y[ix::PHR], t0, obs.time_s).is_some();
            let mut sample = codec::fast_sample(&self.opts.rig_id, wall_ns(), &obs, key);
            if let Some(h) = sample.header.as_mut() {
                h.epoch = self.epoch;
            }
            codec::encode_into(&sample, &mut self.buf);
            published_at[(obs.tick as usize) % RING] = Instant::now();
            self.slot.published.store(obs.tick, Ordering::Release);
            let _ = self.fast.put(self.buf.clone()).wait();
            self.slow_outputs(obs.tick);
            if self.pause_at.is_some_and(|n| obs.tick >= n) {
                self.paused = true;
                self.pause_at = None;
                // Announced, so a soak runner waits on the event instead of polling.
                let m = pb::RigEvent {
                    header: self.header(obs.tick, obs.time_s),
                    kind: "paused".into(),
                    detail_json: serde_json::json!({ "tick": obs.tick, "epoch": self.epoch }).to_string(),
                };
                self.send(Out::Event(m.encode_to_vec()));
            }
            done += 1;
            window_ticks += 1;
            let cpu = thread_cpu_ns().saturating_sub(cpu_start);
            let wall = t_start.elapsed().as_nanos() as u64;
            let cpu_io = cpu.saturating_sub(cpu_physics);
            for (h, v) in [
                (&mut tet_wall, wall),
                (&mut w_wall, wall),
                (&mut tet_cpu, cpu),
                (&mut w_cpu, cpu),
                (&mut tet_physics, cpu_physics),
                (&mut tet_io, cpu_io),
            ] {
                let _ = h.record(v.max(1));
            }

            if obs.tick % self.opts.status_every_ticks == 0 {
                let dt = window_start.elapsed().as_secs_f64();
                let rate = if dt > 0.0 { window_ticks as f64 / dt } else { 0.0 };
                self.publish_status(obs.tick, obs.time_s, rate, self.paused, [&w_wall, &w_cpu, &w_rtt]);
                for h in [&mut w_wall, &mut w_cpu, &mut w_rtt] {
                    h.reset();
                }
                (window_start, window_ticks) = (Instant::now(), 0);
            }

            match mode {
                LoopMode::Realtime => {
                    let now = Instant::now();
                    if now > deadline {
                        self.report.overruns += 1;
                        if cpu > period_ns {
                            self.report.overruns_rig += 1;
                        } else {
                            self.report.overruns_machine += 1;
                        }
                        deadline = now + period;
                    } else {
                        sleep_until(deadline);
                        deadline += period;
                    }
                }
                LoopMode::Lockstep => {
                    answer = self.wait_for(obs.tick, &mut rtt, &mut w_rtt, &published_at)?;
                    if answer.is_none() {
                        self.report.missed_commands += 1;
                    }
                }
                LoopMode::Free => {}
            }
        }
        let wall = start.elapsed().as_secs_f64();
        let r = &mut self.report;
        r.ticks = done;
        r.wall_time_s = wall;
        r.achieved_rate_hz = if wall > 0.0 { done as f64 / wall } else { 0.0 };
        r.tet_wall = Percentiles::of(&tet_wall);
        (r.tet_p50_us, r.tet_p99_us, r.tet_max_us) =
            (r.tet_wall.p50_us, r.tet_wall.p99_us, r.tet_wall.max_us);
        r.tet_cpu = Percentiles::of(&tet_cpu);
        r.tet_cpu_physics = Percentiles::of(&tet_physics);
        r.tet_cpu_io = Percentiles::of(&tet_io);
        r.round_trip = Percentiles::of(&rtt);
        self.fill_counts();
        Ok(())
    }

    /// Lockstep: the command answering `tick`, waiting up to the configured time and re-sending
    /// the sample (a controller that missed it answers a repeat with its cached command).
    fn wait_for(
        &mut self,
        tick: u64,
        rtt: &mut Histogram<u64>,
        w_rtt: &mut Histogram<u64>,
        published_at: &[Instant],
    ) -> Result<Option<Command>, NodeError> {
        let wait =
            if self.report.last_answered_tick == 0 { self.opts.startup_wait } else { self.opts.command_wait };
        let deadline = Instant::now() + wait;
        let mut resend = Instant::now() + RESEND;
        let poisoned = || NodeError::Zenoh("command slot poisoned".into());
        let mut g = self.slot.latest.lock().map_err(|_| poisoned())?;
        loop {
            if let Some(l) = g.as_ref().filter(|l| l.tick == tick) {
                let d = l.arrived.saturating_duration_since(published_at[(tick as usize) % RING]);
                let _ = rtt.record((d.as_nanos() as u64).max(1));
                let _ = w_rtt.record((d.as_nanos() as u64).max(1));
                self.report.last_answered_tick = tick;
                return Ok(Some(l.command));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            if now >= resend {
                drop(g);
                let _ = self.fast.put(self.buf.clone()).wait();
                resend = now + RESEND;
                g = self.slot.latest.lock().map_err(|_| poisoned())?;
                continue;
            }
            g = self.slot.arrived.wait_timeout(g, deadline.min(resend) - now).map_err(|_| poisoned())?.0;
        }
    }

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
    fn slow_outputs(&mut self, tick: u64) {
        let t = self.rig.time_s();
        if tick % self.cfg.ground_truth_decimation.max(1) as u64 == 0 {
            let g = self.rig.ground_truth();
            let ids = self.rig.faults.active().map(|e| e.id).collect();
            let m = codec::ground_truth(self.header(tick, t), &g, ids);
            if self.opts.keep_truth {
                self.truth.push(g);
            }
            self.send(Out::Truth(m.encode_to_vec()));
        }
        let due = self.rig.sensors.sample_due_thermocouples(t);
        if due.iter().any(Option::is_some) {
            let m = pb::ThermocoupleSample {
                header: self.header(tick, t),
                temperature_c: due.iter().map(|r| r.map_or(f64::NAN, |r| r.temp_c)).collect(),
                valid: due.iter().map(|r| r.is_some_and(|r| r.valid)).collect(),
            };
            self.send(Out::Thermocouple(m.encode_to_vec()));
        }
        while self.events_sent < self.rig.events.len() {
            let e = self.rig.events[self.events_sent].clone();
            self.events_sent += 1;
            let json = serde_json::to_value(&e).unwrap_or_default();
            let kind = json.get("event").and_then(|k| k.as_str()).unwrap_or("unknown").to_string();
            let m = pb::RigEvent { header: self.header(tick, t), kind, detail_json: json.to_string() };
            self.send(Out::Event(m.encode_to_vec()));
        }
    }

    fn fill_counts(&mut self) {
        let r = &mut self.report;
        r.rejected_messages =
            self.slot.rejected.load(Ordering::Relaxed) + self.rejected_req.load(Ordering::Relaxed);
        r.duplicate_commands = self.slot.duplicates.load(Ordering::Relaxed);
        r.stale_commands = self.slot.stale.load(Ordering::Relaxed);
        r.rejected_commands = self.rig.rejected_commands();
        r.dropped_outputs = self.dropped;
        r.watchdog_events =
            self.rig.events.iter().filter(|e| matches!(e, RigEvent::Watchdog { .. })).count() as u64;
        r.first_contact_s = self.rig.first_contact_s();
        r.bearing_failed_at_s = self.rig.bearing_failed_at_s();
        let [top, bottom] = self.rig.levitated_max_orbit_m().map(|m| m * 1e6);
        r.levitated_max_orbit_um = Orbit { top, bottom };
    }

    fn publish_status(&mut self, tick: u64, time_s: f64, rate: f64, paused: bool, w: [&Histogram<u64>; 3]) {
        self.fill_counts();
        let [wall, cpu, rtt] = w.map(Percentiles::of);
        let r = &self.report;
        let m = pb::RigStatus {
            header: self.header(tick, time_s),
            overruns: r.overruns,
            tet_p50_us: wall.p50_us,
            tet_p99_us: wall.p99_us,
            tet_max_us: wall.max_us,
            round_trip_p50_us: rtt.p50_us,
            round_trip_p99_us: rtt.p99_us,
            rejected_messages: r.rejected_messages,
            rejected_commands: r.rejected_commands,
            watchdog_fired: self.rig.watchdog_fired(),
            active_fault_ids: self.rig.faults.active().map(|e| e.id).collect(),
            overruns_rig: r.overruns_rig,
            overruns_machine: r.overruns_machine,
            achieved_rate_hz: rate,
            round_trip_p999_us: rtt.p999_us,
            round_trip_max_us: rtt.max_us,
            tet_cpu_p50_us: cpu.p50_us,
            tet_cpu_p99_us: cpu.p99_us,
            missed_commands: r.missed_commands,
            duplicate_commands: r.duplicate_commands,
            stale_commands: r.stale_commands,
            dropped_outputs: r.dropped_outputs,
            paused,
            mode: r.mode.clone(),
        };
        self.send(Out::Status(m.encode_to_vec()));
    }

    /// Replaces the rig with a fresh one built from `cfg`: a new epoch, nothing carried over.
    fn reset(&mut self, cfg: &RigConfig) -> Result<(), NodeError> {
        self.rig = new_rig(&self.params, cfg, &self.opts)?;
        self.events_sent = 0;
        self.used_tick = 0;
        self.epoch += 1;
        self.slot.epoch.store(self.epoch, Ordering::Release);
        if let Ok(mut g) = self.slot.latest.lock() {
            *g = None;
        }
        self.slot.published.store(0, Ordering::Release);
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
        cfg.validate()?;
        Ok(cfg)
    }

    fn handle(&mut self, r: Request) -> Result<(), NodeError> {
        match r {
            Request::Fault(req, q) => {
                self.report.fault_requests += 1;
                let reply = self.fault_request(req);
                self.send(Out::Reply(q, reply.encode_to_vec()));
            }
            Request::Control(req, q) => {
                self.report.control_requests += 1;
                let mut reply = pb::ControlReply::default();
                use pb::rig_control::Action;
                match req.action {
                    Some(Action::Reset(true)) => {
                        let cfg = self.cfg.clone();
                        if let Err(e) = self.reset(&cfg) {
                            reply.error = format!("reset: {e}");
                        }
                    }
                    Some(Action::ResetTo(r)) => {
                        let faults: Result<Vec<_>, _> =
                            r.fault_specs.iter().map(|s| faults::parse_fault(s)).collect();
                        match (self.reset_config(&r), faults) {
                            (Ok(cfg), Ok(faults)) => match self.reset(&cfg) {
                                Ok(()) => {
                                    for (f, at) in faults {
                                        self.rig.inject(f, at);
                                    }
                                    self.paused = false;
                                    self.pause_at = (r.run_ticks > 0).then_some(r.run_ticks);
                                }
                                Err(e) => reply.error = format!("reset: {e}"),
                            },
                            (Err(e), _) => reply.error = e,
                            (_, Err(e)) => reply.error = format!("reset_to.fault_specs: {e}"),
                        }
                    }
                    Some(Action::Pause(true)) => self.paused = true,
                    Some(Action::Resume(true)) => self.paused = false,
                    Some(Action::SetSpeedRevPerMin(v)) => {
                        if v.is_finite() && (0.0..=MAX_SET_SPEED_RPM).contains(&v) {
                            self.rig.cfg.motor.set_speed_rev_per_min = v;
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
                reply.paused = self.paused;
                reply.set_speed_rev_per_min = self.rig.cfg.motor.set_speed_rev_per_min;
                reply.tick = self.rig.ticks();
                reply.state_digest = state_digest(&self.rig.integrator.y);
                reply.epoch = self.epoch;
                self.send(Out::Reply(q, reply.encode_to_vec()));
            }
        }
        Ok(())
    }

    fn fault_request(&mut self, req: pb::FaultRequest) -> pb::FaultReply {
        use pb::fault_request::Action;
        let mut reply = pb::FaultReply::default();
        match req.action {
            Some(Action::Inject(i)) => match faults::parse_fault(&i.spec) {
                Ok((fault, spec_at)) => match i.at_s.or(spec_at) {
                    Some(t) if !t.is_finite() || t < 0.0 => {
                        reply.error = format!("at_s = {t}: must be a finite time ≥ 0 [s]")
                    }
                    at => reply.acknowledged_id = self.rig.inject(fault, at),
                },
                Err(e) => reply.error = e.to_string(),
            },
            Some(Action::Clear(id)) => {
                if !self.rig.clear_fault(id) {
                    reply.error = format!("no active or scheduled fault with id {id}");
                }
            }
            Some(Action::ClearAll(_)) => self.rig.clear_all_faults(),
            Some(Action::List(_)) | None => {}
        }
        if !reply.error.is_empty() {
            self.rejected_req.fetch_add(1, Ordering::Relaxed);
        }
        reply.faults = self
            .rig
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
}

/// FNV-1a over the bits of a state vector.
pub fn state_digest(y: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in y {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Highest spin-motor set speed a control request may ask for [rev/min]: 50% above the rig's
/// 40,000 rev/min design speed, beyond which a real rig's overspeed trip would act.
pub const MAX_SET_SPEED_RPM: f64 = 60_000.0;

fn mode_name(m: LoopMode) -> &'static str {
    match m {
        LoopMode::Realtime => "realtime",
        LoopMode::Lockstep => "lockstep",
        LoopMode::Free => "free",
    }
}

/// Sleeps to `deadline`: the OS sleep while more than its wake-up slack remains, then yielding
/// (so that a controller sharing the core still runs) until the deadline.
fn sleep_until(deadline: Instant) {
    const SLACK: Duration = Duration::from_micros(150);
    let now = Instant::now();
    if deadline > now + SLACK {
        std::thread::sleep(deadline - now - SLACK);
    }
    while Instant::now() < deadline {
        std::thread::yield_now();
    }
}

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

impl From<RigError> for NodeError {
    fn from(e: RigError) -> Self {
        NodeError::Rig(e.to_string())
    }
}
