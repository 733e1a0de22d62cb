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
use std::sync::mpsc::{self};
use std::sync::Arc;

use super::codec::Wire;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use super::node::{NodeError, RESEND};
use super::{keys::RigKeys, pb};
use crate::rig::clock::RealClock;
use crate::rig::runner::{self, Answer, LoopError, RunOptions};
use crate::rig::{GroundTruth, LoopMode, Rig, RigConfig, RigEvent};
use crate::rig_params::RigParams;

pub use crate::rig::runner::Percentiles;

mod inbox;
mod link;
mod options;
mod outbox;
mod port;
mod report;
mod requests;
mod shared;
mod udp;

pub use crate::rig::state_digest;
pub use options::{apply_rt, OnControllerLost, RtOptions, ServiceOptions};
pub use report::{Orbit, ServiceReport};
pub use requests::{describe, COORDINATES, MAX_LEASE_S, MAX_SET_SPEED_RPM};

use inbox::{on_command, on_presence, request_queryable};
use outbox::outbox;
use port::ZenohPort;
use shared::{expected, new_rig, z, ForeignLedger, Out, Presence, Request, Shared};
pub use shared::{MAX_FOREIGN_IDS, OTHER_IDS};
pub use udp::UdpLinkOptions;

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
    /// Every event the service published, in order (`events.json`).
    pub events: Vec<RigEvent>,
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
    let mut events = port::EventQueue::default();
    let rig = new_rig(&params, &cfg, &opts, &mut events)?;
    let limit = cfg.command_limit_a();
    let clock = RealClock::new();

    let shared = Arc::new(Shared {
        published: AtomicU64::new(0),
        epoch: AtomicU64::new(0),
        rejected: AtomicU64::new(0),
        foreign: AtomicU64::new(0),
        driving_id: std::sync::RwLock::new(opts.controller_id.clone()),
        foreign_pending: AtomicBool::new(false),
        foreign_ids: std::sync::Mutex::new(ForeignLedger::default()),
        stale: AtomicU64::new(0),
        unpublished: AtomicU64::new(0),
        dropped: AtomicU64::new(0),
        controllers: std::sync::Mutex::new(Presence::default()),
        driving_presence: std::sync::atomic::AtomicU8::new(shared::NEVER_SEEN),
        presence_changed: AtomicBool::new(false),
        outbox_depth: AtomicU64::new(0),
        answer_depth: AtomicU64::new(0),
    });
    // Controllers come and go: the driving one's token going makes a lockstep loop wait for it.
    let presence_sub = {
        let shared = shared.clone();
        session
            .liveliness()
            .declare_subscriber(keys.alive_controllers())
            .history(true)
            .callback(move |s| {
                on_presence(&shared, s.key_expr().as_str(), s.kind() == zenoh::sample::SampleKind::Put)
            })
            .wait()
            .map_err(z)?
    };
    // Answers: bounded, so a flood costs the loop nothing but a full queue (counted). They come
    // on zenoh's command key, or over the UDP link alone when it is asked for.
    let (ans_tx, ans_rx) = mpsc::sync_channel::<Answer>(256);
    let (cmd_sub, udp) = match opts.udp {
        None => {
            let shared = shared.clone();
            let sub = session
                .declare_subscriber(keys.command())
                .callback(move |sample| {
                    on_command(&shared, &ans_tx, &clock, &sample.payload().to_bytes(), limit)
                })
                .wait()
                .map_err(z)?;
            (Some(sub), None)
        }
        Some(u) => {
            u.check().map_err(NodeError::Udp)?;
            let poll = opts.mode == LoopMode::Realtime;
            let (out, inbound) = udp::start(&u, &opts.rig_id, shared.clone(), ans_tx, clock, limit, poll)
                .map_err(|e| NodeError::Udp(format!("binding {}: {e}", u.bind)))?;
            (None, Some((out, inbound)))
        }
    };
    let (udp_out, udp_in) = match udp {
        Some((o, i)) => (Some(o), i),
        None => (None, None),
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
    let description = describe(&opts.rig_id, &opts.controller_id, &params, &cfg).to_wire();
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
        let (keys, shared) = (keys.clone(), shared.clone());
        std::thread::Builder::new()
            .name("rig-outbox".into())
            .spawn(move || outbox(session, keys, out_rx, &shared.outbox_depth))
            .map_err(|e| NodeError::Zenoh(format!("spawning the outbox: {e}")))?
    };

    let link =
        link::LinkMonitor::start(session, &opts.rig_id, cfg.tick_rate_hz, out_tx.clone(), shared.clone())?;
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
            run.arm_timeout_ns = u64::try_from(opts.arm_timeout.as_nanos()).unwrap_or(u64::MAX);
            run.resend_ns = RESEND.as_nanos() as u64;
            run.status_every_ticks = opts.status_every_ticks;
            let command_path = match &opts.udp {
                Some(u) => format!("UDP datagrams from {} to {}", u.controller, u.bind),
                None => keys.command(),
            };
            let mut port = ZenohPort {
                expected: expected(&opts.controller_id, &command_path),
                udp: udp_out,
                command_key: keys.command(),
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
                events,
                truth: Vec::new(),
                pause_at: None,
                epoch: 0,
                fault_requests: 0,
                control_requests: 0,
                absent_since: None,
                controller_absences: 0,
                controller_absent_s: 0.0,
                lease: Default::default(),
            };
            let mut rig = rig;
            let r = runner::run(&mut rig, &mut port, &clock, run);
            // A physics error keeps its report: the caller writes it, then ends with the error.
            let (r, physics_error) = match r {
                Err(LoopError::Physics { error, report }) => (Ok(*report), Some(error.to_string())),
                other => (other, None),
            };
            let outages = link.finish();
            let report = r.map(|rr| {
                let mut report = port.report(&rig, rr, warnings);
                (report.link_outages, report.link_outage_s) = (outages.count, outages.total_s);
                report
            });
            // Dropping the last sender ends the outbox once it has sent what is queued.
            let ZenohPort { out_tx, truth, events, .. } = port;
            drop(out_tx);
            let _ = outbox.join();
            drop((cmd_sub, fault_q, control_q, describe_q, alive, presence_sub));
            if let Some(u) = udp_in {
                u.stop.store(true, Ordering::Relaxed);
                let _ = u.thread.join();
            }
            Ok(ServiceOutput { rig, report: report?, physics_error, truth, events: events.log })
        })
        .map_err(|e| NodeError::Zenoh(format!("spawning the rig loop: {e}")))?;
    Ok(ServiceHandle { stop, thread })
}
