//! What comes in from the network, on zenoh's threads: the request queryables and the command
//! callback, each decoding and checking before anything reaches the loop.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::Arc;

use zenoh::query::Query;
use zenoh::Wait;

use super::shared::{z, Request, Shared, GONE, PRESENT};
use crate::rig::clock::{Clock, RealClock};
use crate::rig::runner::Answer;
use crate::transport::codec::Wire;
use crate::transport::node::NodeError;
use crate::transport::{codec, pb};

/// What a request queryable makes of a query: the request for the loop, or the refusal to reply.
/// (A refusal is rare, and boxed: a query is large.)
pub(super) type ParseRequest = fn(&[u8], Query) -> Result<Request, Box<(Query, Vec<u8>)>>;

/// A queryable on `key` whose well-formed queries go to the loop; a malformed one is counted and
/// refused at once, from zenoh's thread.
pub(super) fn request_queryable(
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
pub(super) fn forward(tx: &SyncSender<Request>, r: Request, key: &str, rejected: &AtomicU64) {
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

/// Controllers whose liveliness token the rig tracks at most (a stranger declaring tokens by the
/// thousand costs a bounded set).
const MAX_TRACKED_CONTROLLERS: usize = 256;

/// A controller's liveliness token came (`up`) or went, on zenoh's thread: tracked, and when it is
/// the driving controller's, its state changes and the loop is told.
pub(super) fn on_presence(shared: &Shared, key: &str, up: bool) {
    let Some(id) = key.rsplit('/').next() else { return };
    {
        let mut p = shared.controllers.lock().unwrap_or_else(|e| e.into_inner());
        if !up {
            p.up.remove(id);
        } else if p.up.len() < MAX_TRACKED_CONTROLLERS {
            p.up.insert(id.to_string());
        }
    }
    if id == *shared.driving_id.read().unwrap_or_else(|e| e.into_inner()) {
        shared.driving_presence.store(if up { PRESENT } else { GONE }, Ordering::Release);
        shared.presence_changed.store(true, Ordering::Release);
    }
}

/// The command callback: decode and check (sender, epoch, a published sample), stamp the arrival
/// and hand the answer to the loop, which judges whether it is on time.
pub(super) fn on_command(
    shared: &Shared,
    tx: &SyncSender<Answer>,
    clock: &RealClock,
    bytes: &[u8],
    limit: f64,
) {
    let arrived_ns = clock.now_ns();
    let Ok(d) = codec::decode_command_from(bytes, limit) else {
        shared.rejected.fetch_add(1, Ordering::Relaxed);
        return;
    };
    if d.controller_id != *shared.driving_id.read().unwrap_or_else(|e| e.into_inner()) {
        shared.foreign.fetch_add(1, Ordering::Relaxed);
        if shared.foreign_ids.lock().unwrap_or_else(|e| e.into_inner()).count(&d.controller_id) {
            shared.foreign_pending.store(true, Ordering::Release);
        }
        return;
    }
    queue_answer(shared, tx, d.epoch, d.tick, d.command, arrived_ns);
}

/// The driving controller's answer, from either link: refused as stale (another epoch) or
/// unpublished (a sample never sent), else queued for the loop (counted as dropped when the
/// queue is full).
pub(super) fn queue_answer(
    shared: &Shared,
    tx: &SyncSender<Answer>,
    epoch: u64,
    tick: u64,
    command: crate::rig::controller::Command,
    arrived_ns: u64,
) {
    if epoch != shared.epoch.load(Ordering::Acquire) {
        shared.stale.fetch_add(1, Ordering::Relaxed);
        return;
    }
    if tick > shared.published.load(Ordering::Acquire) {
        // Answers a sample never sent: forged or confused.
        shared.unpublished.fetch_add(1, Ordering::Relaxed);
        return;
    }
    let a = Answer { tick, epoch, command, arrived_ns };
    shared.answer_depth.fetch_add(1, Ordering::Relaxed);
    if tx.try_send(a).is_err() {
        shared.answer_depth.fetch_sub(1, Ordering::Relaxed);
        shared.dropped.fetch_add(1, Ordering::Relaxed);
    }
}
