//! The outbox thread: it publishes the slower outputs and sends the replies.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::Receiver;

use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use super::shared::Out;
use crate::transport::keys::RigKeys;

pub(super) fn outbox(session: zenoh::Session, keys: RigKeys, rx: Receiver<Out>, depth: &AtomicU64) {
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
        depth.fetch_sub(1, Ordering::Relaxed);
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
