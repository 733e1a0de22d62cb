//! The rig's link to the network, watched: a thread asks zenoh ten times a second how many
//! routers and peers this session is connected to. When there were some and none are left (the
//! router restarted, the cable went), a `link_lost` event is queued and the log says so; when
//! zenoh has reconnected (it retries the configured endpoints by itself), a `link_restored`
//! event says how long the outage lasted. Events queued while the link is down reach no one: the
//! `link_restored` event carries what happened, and the report counts every outage.
//!
//! What the loop does meanwhile is its policy: in lockstep and paced it waits for the answers
//! (and arms again once the controller is back), in real time the watchdog decides.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::Arc;
use std::time::Duration;

use zenoh::Wait;

use super::shared::{header, Out, Shared};
use crate::rig::RigEvent;
use crate::transport::codec;
use crate::transport::codec::Wire;
use crate::transport::node::NodeError;

/// How often the link is looked at.
const EVERY: Duration = Duration::from_millis(100);

/// The outages a monitor saw.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Outages {
    pub(super) count: u64,
    pub(super) total_s: f64,
}

pub(super) struct LinkMonitor {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Outages>>,
}

impl LinkMonitor {
    pub(super) fn start(
        session: &zenoh::Session,
        rig_id: &str,
        tick_rate_hz: f64,
        out: SyncSender<Out>,
        shared: Arc<Shared>,
    ) -> Result<Self, NodeError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (session, rig_id, stop2) = (session.clone(), rig_id.to_string(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("rig-link".into())
            .spawn(move || watch(&session, &rig_id, tick_rate_hz, &out, &shared, &stop2))
            .map_err(|e| NodeError::Zenoh(format!("spawning the link monitor: {e}")))?;
        Ok(Self { stop, thread: Some(thread) })
    }

    /// Stops watching; the outages seen (one still going counts to now).
    pub(super) fn finish(mut self) -> Outages {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or_default()
    }
}

impl Drop for LinkMonitor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Routers and peers this session is connected to.
fn neighbours(session: &zenoh::Session) -> usize {
    let info = session.info();
    info.routers_zid().wait().count() + info.peers_zid().wait().count()
}

fn watch(
    session: &zenoh::Session,
    rig_id: &str,
    tick_rate_hz: f64,
    out: &SyncSender<Out>,
    shared: &Shared,
    stop: &AtomicBool,
) -> Outages {
    let mut outages = Outages::default();
    let mut ever_connected = false;
    let mut lost: Option<(std::time::Instant, u64)> = None;
    let event = |e: RigEvent| {
        let tick = shared.published.load(Ordering::Acquire);
        let epoch = shared.epoch.load(Ordering::Acquire);
        let m = codec::event(header(rig_id, tick, tick as f64 / tick_rate_hz, epoch), &e);
        shared.outbox_depth.fetch_add(1, Ordering::Relaxed);
        if out.try_send(Out::Event(m.to_wire())).is_err() {
            shared.outbox_depth.fetch_sub(1, Ordering::Relaxed);
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let n = neighbours(session);
        let tick = shared.published.load(Ordering::Acquire);
        match (n > 0, lost) {
            (false, None) if ever_connected => {
                tracing::warn!("rig `{rig_id}`: lost every router and peer at tick {tick}; zenoh reconnects");
                lost = Some((std::time::Instant::now(), tick));
                event(RigEvent::LinkLost { tick });
            }
            (true, Some((since, lost_tick))) => {
                let outage_s = since.elapsed().as_secs_f64();
                outages.count += 1;
                outages.total_s += outage_s;
                lost = None;
                tracing::warn!("rig `{rig_id}`: link restored after {outage_s:.3} s ({n} routers and peers)");
                event(RigEvent::LinkRestored { tick, lost_at_tick: lost_tick, outage_s, neighbours: n });
            }
            (true, None) => ever_connected = true,
            _ => {}
        }
        std::thread::sleep(EVERY);
    }
    if let Some((since, _)) = lost {
        outages.count += 1;
        outages.total_s += since.elapsed().as_secs_f64();
    }
    outages
}
