//! The bridge's Foxglove services, `/flywheel/fault` and `/flywheel/control`: each call is
//! queued for the request thread, decoded from JSON or protobuf, refused when it would change the
//! rig and injection is off, forwarded to the rig's queryable, and answered in its own encoding.

use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc};
use std::time::Duration;

use foxglove::remote_common::service::{Handler, Request, Responder};
use serde_json::{json, Value};

use super::{Shared, FAULT_SERVICE};
use crate::transport::codec::Wire;
use crate::transport::{keys::RigKeys, pb};

/// A service call waiting for the rig.
pub(super) struct Call {
    service: &'static str,
    encoding: String,
    payload: Vec<u8>,
    responder: Responder,
}

/// The request thread: answers queued calls until the last sender (the bridge's and the
/// services') is gone, counting each as forwarded or refused.
pub(super) fn answer(
    session: &zenoh::Session,
    keys: &RigKeys,
    calls: &mpsc::Receiver<Call>,
    allow_inject: bool,
    timeout: Duration,
    shared: &Shared,
) {
    while let Ok(call) = calls.recv() {
        let (reply, ok) = serve_call(session, keys, &call, allow_inject, timeout);
        let counter = if ok { &shared.forwarded } else { &shared.refused };
        counter.fetch_add(1, Ordering::Relaxed);
        let mut responder = call.responder;
        responder.set_encoding(call.encoding.clone());
        match reply {
            Ok(bytes) => responder.respond_ok(bytes),
            Err(msg) => responder.respond_err(msg),
        }
    }
}

/// Queues a service call for the request thread, refusing at once when it is busy.
pub(super) struct Forward {
    pub(super) service: &'static str,
    pub(super) queue: mpsc::SyncSender<Call>,
    pub(super) shared: Arc<Shared>,
}

impl Handler for Forward {
    fn call(&self, request: Request, responder: Responder) {
        let call = Call {
            service: self.service,
            encoding: request.encoding().to_string(),
            payload: request.payload().to_vec(),
            responder,
        };
        if let Err(mpsc::TrySendError::Full(c) | mpsc::TrySendError::Disconnected(c)) =
            self.queue.try_send(call)
        {
            self.shared.refused.fetch_add(1, Ordering::Relaxed);
            c.responder.respond_err("the bridge is busy with 16 requests; try again".into());
        }
    }
}

/// Serves one call: decodes it, refuses what changes the rig unless allowed, forwards it and
/// encodes the rig's reply. The flag says whether it reached the rig.
fn serve_call(
    session: &zenoh::Session,
    keys: &RigKeys,
    call: &Call,
    allow_inject: bool,
    timeout: Duration,
) -> (Result<Vec<u8>, String>, bool) {
    let json = match call.encoding.as_str() {
        "json" => true,
        "protobuf" => false,
        e => return (Err(format!("encoding `{e}`: send json or protobuf")), false),
    };
    let refused = |what: &str| {
        Err(format!(
            "refused: {what} from the view is off; restart the bridge with --allow-inject to allow it"
        ))
    };
    // The request in either encoding, whether it changes the rig (listing and querying do not),
    // and where it goes.
    let parsed = if call.service == FAULT_SERVICE {
        request(json, &call.payload, fault_from_json).map(|r: pb::FaultRequest| {
            let changes = !matches!(r.action, Some(pb::fault_request::Action::List(_)));
            (keys.fault(), r.to_wire(), changes)
        })
    } else {
        request(json, &call.payload, control_from_json).and_then(|r: pb::RigControl| {
            if matches!(r.action, Some(pb::rig_control::Action::TakeOver(_))) {
                return Err(
                    "refused: a controller takeover is asked of the rig directly, not through the view"
                        .into(),
                );
            }
            let changes = !matches!(r.action, Some(pb::rig_control::Action::Query(_)));
            Ok((keys.control(), r.to_wire(), changes))
        })
    };
    let (key, payload, changes_rig) = match parsed {
        Ok(p) => p,
        Err(e) => return (Err(e), false),
    };
    if changes_rig && !allow_inject {
        let what = if call.service == FAULT_SERVICE { "fault injection" } else { "rig control" };
        return (refused(what), false);
    }
    let reply = match crate::transport::node::ask(session, &key, Some(payload), timeout) {
        Ok(b) => b,
        Err(e) => return (Err(e.to_string()), false),
    };
    let out = if !json {
        Ok(reply)
    } else if call.service == FAULT_SERVICE {
        decode::<pb::FaultReply>(&reply).map(|r| fault_reply_json(&r).to_string().into_bytes())
    } else {
        decode::<pb::ControlReply>(&reply).map(|r| control_reply_json(&r).to_string().into_bytes())
    };
    (out, true)
}

/// A service request from JSON (Foxglove's service-call panel) or from protobuf.
fn request<M: Wire>(
    json: bool,
    bytes: &[u8],
    from_json: fn(&[u8]) -> Result<M, String>,
) -> Result<M, String> {
    if json {
        from_json(bytes)
    } else {
        decode(bytes)
    }
}

fn decode<M: Wire>(bytes: &[u8]) -> Result<M, String> {
    M::from_wire(bytes).map_err(|e| e.to_string())
}

fn json_object(bytes: &[u8]) -> Result<serde_json::Map<String, Value>, String> {
    match serde_json::from_slice::<Value>(bytes) {
        Ok(Value::Object(m)) if !m.is_empty() => Ok(m),
        Ok(_) => Err("the request must be a JSON object with one action".into()),
        Err(e) => Err(format!("the request is not JSON: {e}")),
    }
}

/// `{"inject": SPEC, "at_s": T?} | {"clear": ID} | {"clear_all": true} | {"list": true}`.
pub fn fault_from_json(bytes: &[u8]) -> Result<pb::FaultRequest, String> {
    use pb::fault_request::{Action, Inject};
    let m = json_object(bytes)?;
    let known = ["inject", "at_s", "clear", "clear_all", "list"];
    if let Some(k) = m.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(format!("unknown field `{k}` (expected one of {known:?})"));
    }
    let action = if let Some(v) = m.get("inject") {
        let spec = v.as_str().ok_or("`inject` must be a fault spec string, e.g. \"mb:all:power_loss\"")?;
        crate::rig::faults::parse_fault(spec).map_err(|e| e.to_string())?;
        let at_s = match m.get("at_s") {
            None | Some(Value::Null) => None,
            Some(t) => Some(
                t.as_f64().filter(|t| t.is_finite()).ok_or("`at_s` must be a finite number of seconds")?,
            ),
        };
        Action::Inject(Inject { spec: spec.to_string(), at_s })
    } else if let Some(v) = m.get("clear") {
        let id = v.as_u64().and_then(|i| u32::try_from(i).ok()).ok_or("`clear` must be a fault id")?;
        Action::Clear(id)
    } else if m.get("clear_all").is_some() {
        Action::ClearAll(true)
    } else if m.get("list").is_some() {
        Action::List(true)
    } else {
        return Err("no action: give one of inject, clear, clear_all, list".into());
    };
    Ok(pb::FaultRequest { action: Some(action) })
}

/// `{"reset": true} | {"pause": true} | {"resume": true} | {"set_speed_rev_per_min": X} |
/// {"query": true}`.
pub fn control_from_json(bytes: &[u8]) -> Result<pb::RigControl, String> {
    use pb::rig_control::Action;
    let m = json_object(bytes)?;
    if m.len() != 1 {
        return Err("give exactly one of reset, pause, resume, set_speed_rev_per_min, query".into());
    }
    let (k, v) = m.iter().next().expect("one entry");
    let action = match k.as_str() {
        "reset" => Action::Reset(true),
        "pause" => Action::Pause(true),
        "resume" => Action::Resume(true),
        "query" => Action::Query(true),
        "set_speed_rev_per_min" => Action::SetSpeedRevPerMin(
            v.as_f64().filter(|s| s.is_finite()).ok_or("`set_speed_rev_per_min` must be a finite number")?,
        ),
        other => {
            return Err(format!(
                "unknown action `{other}` (expected reset, pause, resume, set_speed_rev_per_min or query)"
            ))
        }
    };
    Ok(pb::RigControl { action: Some(action), ..Default::default() })
}

fn fault_reply_json(r: &pb::FaultReply) -> Value {
    let faults: Vec<Value> = r
        .faults
        .iter()
        .map(|f| {
            let fault =
                serde_json::from_str::<Value>(&f.fault_json).unwrap_or(Value::String(f.fault_json.clone()));
            json!({ "id": f.id, "state": f.state, "at_s": f.at_s, "fault": fault })
        })
        .collect();
    json!({ "acknowledged_id": r.acknowledged_id, "error": r.error, "faults": faults })
}

fn control_reply_json(r: &pb::ControlReply) -> Value {
    json!({
        "error": r.error,
        "paused": r.paused,
        "set_speed_rev_per_min": r.set_speed_rev_per_min,
        "tick": r.tick,
        "epoch": r.epoch,
        "state_digest": format!("{:016x}", r.state_digest),
    })
}
