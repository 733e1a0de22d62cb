//! What the service's threads share: the counts and the loop's progress, the requests the loop
//! serves, the messages the outbox publishes, and the helpers that stamp and build them.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8};
use std::sync::{Mutex, RwLock};

use zenoh::query::Query;

use super::options::ServiceOptions;
use crate::rig::{EventSink, Rig, RigConfig};
use crate::rig_params::RigParams;
use crate::transport::node::NodeError;
use crate::transport::pb;

/// Counts and the loop's progress, shared between the command callback and the loop.
pub(super) struct Shared {
    /// The newest sample the loop has published: commands may only answer it or older ones.
    pub(super) published: AtomicU64,
    /// The current epoch (see `Header.epoch`): answers from another epoch are stale.
    pub(super) epoch: AtomicU64,
    pub(super) rejected: AtomicU64,
    pub(super) foreign: AtomicU64,
    /// The controller id the rig drives from (changed only by a takeover request).
    pub(super) driving_id: RwLock<String>,
    /// Set when a sender is waiting in `foreign_ids` to be announced: the loop looks at the flag,
    /// and takes the ledger's lock only then (and never waits for it).
    pub(super) foreign_pending: AtomicBool,
    /// The foreign commands by sender, and the senders not yet announced.
    pub(super) foreign_ids: Mutex<ForeignLedger>,
    pub(super) stale: AtomicU64,
    pub(super) unpublished: AtomicU64,
    /// Answers that found the loop's queue full.
    pub(super) dropped: AtomicU64,
    /// The controllers whose liveliness token is up.
    pub(super) controllers: Mutex<Presence>,
    /// The driving controller: never seen, present or gone (`inbox::{NEVER_SEEN, PRESENT, GONE}`).
    pub(super) driving_presence: AtomicU8,
    /// Set when the driving controller's presence changed, for the loop to announce.
    pub(super) presence_changed: AtomicBool,
    /// Messages in the outbox's queue, and answers in the loop's.
    pub(super) outbox_depth: AtomicU64,
    pub(super) answer_depth: AtomicU64,
}

/// A request the loop must act on, with the query to answer.
pub(super) enum Request {
    Fault(pb::FaultRequest, Query),
    Control(pb::RigControl, Query),
}

/// What the outbox publishes.
pub(super) enum Out {
    Truth(Vec<u8>),
    Thermocouple(Vec<u8>),
    Status(Vec<u8>),
    Event(Vec<u8>),
    Reply(Query, Vec<u8>),
}

/// Whom the loop waits for, as a failed arming names it.
pub(super) fn expected(controller_id: &str, command_key: &str) -> String {
    format!("controller `{controller_id}` (commands on {command_key})")
}

pub(super) fn z<E: std::fmt::Display>(e: E) -> NodeError {
    NodeError::Zenoh(e.to_string())
}

pub(super) fn new_rig(
    params: &RigParams,
    cfg: &RigConfig,
    opts: &ServiceOptions,
    events: &mut dyn EventSink,
) -> Result<Rig, NodeError> {
    let mut rig = Rig::new(params.clone(), cfg.clone())?;
    if let Some(t) = opts.run_end_s {
        rig.set_run_end(t);
    }
    for &(f, at) in &opts.faults {
        rig.inject(f, at, events)?;
    }
    Ok(rig)
}

/// A message header as the rig stamps it.
pub(super) fn header(rig_id: &str, tick: u64, time_s: f64, epoch: u64) -> Option<pb::Header> {
    Some(pb::Header {
        rig_id: rig_id.to_string(),
        tick,
        sim_time_s: time_s,
        wall_time_unix_ns: wall_ns(),
        epoch,
    })
}

pub(super) fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// The controllers whose liveliness token is up.
#[derive(Debug, Default)]
pub(crate) struct Presence {
    pub(crate) up: std::collections::BTreeSet<String>,
}

/// The driving controller's presence, as [`Shared::driving_presence`] holds it.
pub(super) const NEVER_SEEN: u8 = 0;
pub(super) const PRESENT: u8 = 1;
pub(super) const GONE: u8 = 2;

/// Senders told apart in the foreign-command counts; commands from further ids are counted
/// together under [`OTHER_IDS`].
pub const MAX_FOREIGN_IDS: usize = 16;
/// The count of foreign commands from ids beyond the first [`MAX_FOREIGN_IDS`].
pub const OTHER_IDS: &str = "(other ids)";
/// Longest sender id kept as it came [chars]; a longer one is kept cut, with `…`.
const MAX_ID_CHARS: usize = 64;

/// Commands from controllers other than the one the rig drives from, by sender id.
#[derive(Debug, Default)]
pub(crate) struct ForeignLedger {
    pub(crate) by_id: std::collections::BTreeMap<String, u64>,
    /// Ids seen for the first time, for the loop to announce.
    pub(crate) unannounced: Vec<String>,
}

impl ForeignLedger {
    /// Counts one command from `id`; true if `id` is new and waits to be announced.
    pub(super) fn count(&mut self, id: &str) -> bool {
        let id = if id.chars().count() > MAX_ID_CHARS {
            id.chars().take(MAX_ID_CHARS).chain(std::iter::once('…')).collect()
        } else {
            id.to_string()
        };
        if let Some(n) = self.by_id.get_mut(&id) {
            *n += 1;
            false
        } else if self.by_id.len() < MAX_FOREIGN_IDS {
            self.unannounced.push(id.clone());
            self.by_id.insert(id, 1);
            true
        } else {
            *self.by_id.entry(OTHER_IDS.to_string()).or_default() += 1;
            false
        }
    }
}
