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

/// Serves `controller` as the zenoh participant `controller_id`: every fast sample of rig
/// `rig_id` is answered with a command carrying its tick. Runs until the returned guard drops.
pub fn serve_controller<C: Controller + Send + 'static>(
    session: &zenoh::Session,
    rig_id: &str,
    controller_id: &str,
    controller: C,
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
    // (controller, encoded last answer, the (epoch, tick) it answered)
    let ctl = Mutex::new((controller, Vec::with_capacity(128), None::<(u64, u64)>));
    let id = controller_id.to_string();
    let sub = session
        .declare_subscriber(keys.fast_sample())
        .callback(move |sample| {
            let Ok((h, obs)) = codec::decode_fast_sample(&sample.payload().to_bytes()) else {
                return;
            };
            let Ok(mut g) = ctl.lock() else { return };
            let (c, buf, last) = &mut *g;
            let fresh = match *last {
                // A repeated sample (the rig resends while it waits) gets the same answer again:
                // stepping the controller twice on one sample would change its state. An older
                // one is not answered.
                Some((e, t)) if e == h.epoch => {
                    if obs.tick < t {
                        return;
                    }
                    obs.tick > t
                }
                // A reset starts a new epoch: the controller starts afresh with it.
                Some(_) => {
                    c.reset();
                    true
                }
                None => true,
            };
            if fresh {
                let cmd = c.step(&obs);
                let mut m = codec::command(&id, obs.tick, &cmd);
                m.epoch = h.epoch;
                codec::encode_into(&m, buf);
                *last = Some((h.epoch, obs.tick));
            }
            let _ = publisher.put(buf.clone()).wait();
        })
        .wait()
        .map_err(z)?;
    Ok(ControllerGuard { _sub: sub, _alive: alive })
}

/// Keeps a served controller alive; dropping it stops the controller.
pub struct ControllerGuard {
    _sub: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::liveliness::LivelinessToken,
}
