//! Sessions and the controller side of the network layer: a loopback or file-given zenoh
//! configuration, and [`serve_controller`], which answers every fast sample of a rig with a
//! command carrying that sample's tick. The rig side is [`super::service`].

use std::sync::Mutex;
use std::time::Duration;

use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use super::{codec, keys::RigKeys};
use crate::rig::controller::Controller;
use crate::sim::ode::IntegrationError;

/// How often an unanswered sample is sent again while lockstep waits.
pub(crate) const RESEND: Duration = Duration::from_millis(20);

/// Why the network layer failed.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error(transparent)]
    Keys(#[from] super::keys::IdError),
    #[error(transparent)]
    Physics(#[from] IntegrationError),
    #[error(transparent)]
    Loop(#[from] crate::rig::runner::LoopError),
    #[error("rig: {0}")]
    Rig(#[from] crate::rig::RigError),
    #[error(transparent)]
    Config(#[from] crate::rig::RigConfigError),
    #[error("speed {0}: must be a positive number")]
    Speed(f64),
    #[error(transparent)]
    Fault(#[from] crate::rig::faults::FaultRefused),
    #[error("the UDP link: {0}")]
    Udp(String),
}

fn z<E: std::fmt::Display>(e: E) -> NodeError {
    NodeError::Zenoh(e.to_string())
}

/// A zenoh configuration for this machine's loopback: a peer with multicast scouting off that
/// listens on and/or connects to the given TCP endpoints (e.g. `tcp/127.0.0.1:7447`).
pub fn loopback_config(listen: &[String], connect: &[String]) -> Result<zenoh::Config, NodeError> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    c.insert_json5("mode", "\"peer\"").map_err(z)?;
    c.insert_json5("scouting/multicast/enabled", "false").map_err(z)?;
    c.insert_json5("listen/endpoints", &json(listen)).map_err(z)?;
    c.insert_json5("connect/endpoints", &json(connect)).map_err(z)?;
    Ok(c)
}

/// Sends a query to `key` (with `payload`, if any) and returns the first reply's bytes, waiting up
/// to `timeout`: the one request/reply path of the rig's queryables (fault, control, describe).
///
/// A query that no queryable matches ends at once with no reply: a tool started just after the
/// rig, before the rig's queryables are declared or routed to it, would fail at once. Such a
/// query was served by no one, so it is sent again every 50 ms until a reply comes or `timeout`
/// has passed.
pub fn ask(
    session: &zenoh::Session,
    key: &str,
    payload: Option<Vec<u8>>,
    timeout: std::time::Duration,
) -> Result<Vec<u8>, NodeError> {
    const RETRY: std::time::Duration = std::time::Duration::from_millis(50);
    let deadline = std::time::Instant::now() + timeout;
    loop {
        let remaining = deadline.saturating_duration_since(std::time::Instant::now());
        let mut get = session.get(key).timeout(remaining);
        if let Some(p) = &payload {
            get = get.payload(p.clone());
        }
        let replies = get.wait().map_err(|e| NodeError::Zenoh(format!("query {key}: {e}")))?;
        match replies.recv() {
            Ok(reply) => {
                return match reply.result() {
                    Ok(s) => Ok(s.payload().to_bytes().into_owned()),
                    Err(e) => {
                        Err(NodeError::Zenoh(format!("{key}: error reply ({} bytes)", e.payload().len())))
                    }
                };
            }
            Err(_) if std::time::Instant::now() + RETRY < deadline => std::thread::sleep(RETRY),
            Err(_) => {
                return Err(NodeError::Zenoh(format!(
                    "no reply on {key} within {:.1} s",
                    timeout.as_secs_f64()
                )));
            }
        }
    }
}

/// Opens a session (blocking).
pub fn open(config: zenoh::Config) -> Result<zenoh::Session, NodeError> {
    zenoh::open(config).wait().map_err(z)
}

/// Answers a controller keeps, to answer a repeated sample again: the rig resends the sample it
/// waits for, and after a network outage that may be one of the last few (with delay d, up to d
/// samples are in flight).
const KEPT_ANSWERS: usize = 16;

/// A controller's state between samples: the law, its last answers, the newest (epoch, tick).
struct Served<C> {
    controller: C,
    /// The encoded answer to (epoch, tick), by tick modulo [`KEPT_ANSWERS`].
    kept: [(u64, u64, Vec<u8>); KEPT_ANSWERS],
    newest: Option<(u64, u64)>,
}

impl<C: Controller> Served<C> {
    /// The answer to sample (`epoch`, `obs.tick`), or `None` for one too old to answer.
    fn answer(&mut self, id: &str, epoch: u64, obs: &crate::rig::controller::Observation) -> Option<&[u8]> {
        let slot = (obs.tick as usize) % KEPT_ANSWERS;
        let k = &self.kept[slot];
        if self.newest.is_some() && (k.0, k.1) == (epoch, obs.tick) && !k.2.is_empty() {
            // A repeated sample gets the same answer again: stepping the law twice on one
            // sample would change its state.
            return Some(&self.kept[slot].2);
        }
        match self.newest {
            // An older sample not kept is not answered, except sample 0: only a rig that
            // started again sends it after later ones.
            Some((e, t)) if e == epoch && obs.tick < t && obs.tick != 0 => return None,
            Some((e, t)) if e == epoch && obs.tick >= t => {}
            // A new epoch, or a rig that started again: the law starts afresh.
            Some(_) => {
                self.controller.reset();
                for k in &mut self.kept {
                    k.2.clear();
                }
            }
            None => {}
        }
        let cmd = self.controller.step(obs);
        let mut m = codec::command(id, obs.tick, &cmd);
        m.epoch = epoch;
        let k = &mut self.kept[slot];
        codec::encode_into(&m, &mut k.2);
        (k.0, k.1) = (epoch, obs.tick);
        self.newest = Some((epoch, obs.tick));
        Some(&self.kept[slot].2)
    }
}

/// Serves `controller` as the zenoh participant `controller_id`: every fast sample of rig
/// `rig_id` is answered with a command carrying its tick. Runs until the returned guard drops.
pub fn serve_controller<C: Controller + Send + 'static>(
    session: &zenoh::Session,
    rig_id: &str,
    controller_id: &str,
    controller: C,
) -> Result<ControllerGuard, NodeError> {
    serve_controller_watching(session, rig_id, controller_id, controller, |_| {})
}

/// [`serve_controller`], telling `on_rig` when the rig's liveliness token comes (`true`) and goes
/// (`false`: the rig stopped or crashed, or the network between lost it).
pub fn serve_controller_watching<C: Controller + Send + 'static>(
    session: &zenoh::Session,
    rig_id: &str,
    controller_id: &str,
    controller: C,
    on_rig: impl Fn(bool) + Send + Sync + 'static,
) -> Result<ControllerGuard, NodeError> {
    let keys = RigKeys::new(rig_id)?;
    let alive =
        session.liveliness().declare_token(keys.alive_controller(controller_id)?).wait().map_err(z)?;
    let publisher = session
        .declare_publisher(keys.command())
        .priority(Priority::RealTime)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(z)?;
    let served = Mutex::new(Served {
        controller,
        kept: std::array::from_fn(|_| (0, 0, Vec::with_capacity(128))),
        newest: None,
    });
    let id = controller_id.to_string();
    let sub = session
        .declare_subscriber(keys.fast_sample())
        .callback(move |sample| {
            let Ok((h, obs)) = codec::decode_fast_sample(&sample.payload().to_bytes()) else {
                return;
            };
            let Ok(mut g) = served.lock() else { return };
            if let Some(bytes) = g.answer(&id, h.epoch, &obs) {
                let _ = publisher.put(bytes.to_vec()).wait();
            }
        })
        .wait()
        .map_err(z)?;
    let rig = watch_rig(session, rig_id, on_rig)?;
    Ok(ControllerGuard { _sub: sub, _alive: alive, _rig: rig })
}

/// Watches rig `rig_id`'s liveliness token: `on_change(true)` when it appears (at once when it is
/// there already), `on_change(false)` when it goes (the rig stopped or crashed, or the network
/// between lost it). Watching ends when the returned subscriber drops.
pub fn watch_rig(
    session: &zenoh::Session,
    rig_id: &str,
    on_change: impl Fn(bool) + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, NodeError> {
    let keys = RigKeys::new(rig_id)?;
    session
        .liveliness()
        .declare_subscriber(keys.alive_rig())
        .history(true)
        .callback(move |s| on_change(s.kind() == zenoh::sample::SampleKind::Put))
        .wait()
        .map_err(z)
}

/// Keeps a served controller alive; dropping it stops the controller.
pub struct ControllerGuard {
    _sub: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::liveliness::LivelinessToken,
    _rig: zenoh::pubsub::Subscriber<()>,
}
