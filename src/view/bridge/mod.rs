//! The Foxglove bridge: a rig on zenoh, served over the Foxglove WebSocket protocol.
//!
//! Zenoh has no Foxglove connection of its own. The bridge subscribes to every stream of one rig
//! (local or remote, any rig id) and serves the display topics of [`super::display`] with the
//! Foxglove SDK, each channel carrying the contract's protobuf messages with the
//! FileDescriptorSet as its schema, so Foxglove decodes them with no extra files.
//!
//! Nothing in the bridge can slow the rig: it only subscribes. Nothing a viewer does can slow the
//! bridge's subscriber either:
//! - the subscriber's callback drops the fast samples the display will not show and queues the
//!   rest for the bridge's thread, never waiting (a full queue drops, and counts);
//! - that thread builds the display messages and logs them to the SDK's channels, which queue per
//!   viewer and drop data for a viewer that does not keep up;
//! - the rig's description and the service calls, which wait for the rig, have threads of their
//!   own.
//!
//! Fault injection and rig control are Foxglove services (`/flywheel/fault`, `/flywheel/control`),
//! forwarded to the rig's queryables like the fault injector does. They take JSON (what a person
//! types in Foxglove's service-call panel) or protobuf (`FaultRequest`, `RigControl`), and answer
//! in the request's encoding. Requests that change the rig are refused unless the bridge was
//! started with `allow_inject`; listing faults and querying the rig's state are always allowed.
//! The services live in [`services`]; this module is the bridge's setup and display loop.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use foxglove::remote_common::service::{Service, ServiceSchema};
use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, Context, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde::Serialize;
use zenoh::Wait;

use super::display::{self, Decimator, Display, Output};
use crate::transport::codec::{CodecError, Wire};
use crate::transport::{keys::RigKeys, pb, FILE_DESCRIPTOR_SET};

pub mod services;
use services::{Call, Forward};

/// Why the bridge could not start or ask the rig.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("display rate {0} Hz: must be in (0, 50000]")]
    DisplayRate(f64),
    #[error("orbit trail of {0} samples: must be 1 to 10000")]
    Trail(usize),
    #[error("viewer backlog must hold at least one message")]
    Backlog,
    #[error(
        "--allow-inject on {host}, which is not a loopback address: the Foxglove WebSocket has no \
         authentication, so anyone who can reach the port could cut the magnets' power or reset \
         the rig; serve on 127.0.0.1 (the default), or add --allow-remote-inject to accept that"
    )]
    RemoteInject { host: String },
    #[error(transparent)]
    Keys(#[from] crate::transport::keys::IdError),
    #[error("{what}: {reason}")]
    Foxglove { what: String, reason: String },
    #[error("subscribing to {key}: {reason}")]
    Subscribe { key: String, reason: String },
    #[error(transparent)]
    Node(#[from] crate::transport::node::NodeError),
    #[error("the rig's description: {0}")]
    Description(#[from] CodecError),
    #[error("starting a bridge thread: {0}")]
    Thread(#[from] std::io::Error),
}

pub type Result<T, E = BridgeError> = std::result::Result<T, E>;

/// The names of the bridge's services.
pub const FAULT_SERVICE: &str = "/flywheel/fault";
pub const CONTROL_SERVICE: &str = "/flywheel/control";

/// How the bridge runs.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    pub rig_id: String,
    /// Address the WebSocket server listens on (port 0: any free port).
    pub host: String,
    pub port: u16,
    /// Rate of the fast display streams and the orbit views, per simulated second.
    pub display_rate_hz: f64,
    /// Ground-truth samples of orbit trail in each orbit view.
    pub trail_samples: usize,
    /// Forward requests that change the rig (fault injection, reset, pause, …).
    pub allow_inject: bool,
    /// Allow `allow_inject` on a host that is not a loopback address (refused without it).
    pub allow_remote_inject: bool,
    /// How long a forwarded request waits for the rig's reply.
    pub request_timeout: Duration,
    /// Messages queued per viewer before its oldest are dropped.
    pub backlog: usize,
}

impl Default for BridgeOptions {
    fn default() -> Self {
        Self {
            rig_id: "rig-1".into(),
            host: "127.0.0.1".into(),
            port: 8765,
            display_rate_hz: 200.0,
            trail_samples: 100,
            allow_inject: false,
            allow_remote_inject: false,
            request_timeout: Duration::from_secs(5),
            backlog: 1024,
        }
    }
}

impl BridgeOptions {
    /// Checks the options, naming what is wrong.
    pub fn check(&self) -> Result<()> {
        RigKeys::new(&self.rig_id)?;
        if !(self.display_rate_hz.is_finite()
            && self.display_rate_hz > 0.0
            && self.display_rate_hz <= 50_000.0)
        {
            return Err(BridgeError::DisplayRate(self.display_rate_hz));
        }
        if self.trail_samples == 0 || self.trail_samples > 10_000 {
            return Err(BridgeError::Trail(self.trail_samples));
        }
        if self.backlog == 0 {
            return Err(BridgeError::Backlog);
        }
        if self.allow_inject && !self.allow_remote_inject && !is_loopback(&self.host) {
            return Err(BridgeError::RemoteInject { host: self.host.clone() });
        }
        Ok(())
    }

    /// Whether the view may change the rig and can be reached from other machines.
    pub fn remote_inject(&self) -> bool {
        self.allow_inject && !is_loopback(&self.host)
    }
}

/// Whether `host` is reachable from this machine only: `localhost`, 127.0.0.0/8 or `::1`
/// (brackets allowed). Any other name or address, `0.0.0.0` and `::` included, is not: a host
/// name may resolve to anything.
pub fn is_loopback(host: &str) -> bool {
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h.eq_ignore_ascii_case("localhost") || h.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// What the bridge has done, for its report and the benchmark.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeReport {
    /// Samples taken from zenoh, per rig key tail.
    pub received: BTreeMap<String, u64>,
    /// Messages logged per display topic.
    pub published: BTreeMap<String, u64>,
    /// Messages that could not be displayed (undecodable, wrong shape, unknown key).
    pub rejected: u64,
    /// Samples dropped because the bridge's own thread was behind (its queue holds 8192).
    pub dropped: u64,
    /// Whether the rig's description (clearances, tick rate) has arrived.
    pub described: bool,
    /// Rig publish (the header's wall time) to the bridge handing a fast sample to the SDK [µs].
    pub publish_to_log_p50_us: f64,
    pub publish_to_log_p99_us: f64,
    /// Service calls forwarded to the rig, and refused (injection off, bad request, busy).
    pub requests_forwarded: u64,
    pub requests_refused: u64,
    /// Viewers connected now.
    pub viewers: usize,
}

struct Shared {
    /// Samples taken per stream ([`display::STREAMS`] order), on keys of no stream, and dropped
    /// because the bridge's thread was behind.
    received: Vec<AtomicU64>,
    unknown: AtomicU64,
    dropped: AtomicU64,
    /// The rig's tick period [s] as f64 bits, 0 until its description arrives.
    tick_period_bits: AtomicU64,
    latency: Mutex<hdrhistogram::Histogram<u64>>,
    forwarded: AtomicU64,
    refused: AtomicU64,
}

/// A running bridge; dropping it stops the server.
pub struct Bridge {
    server: Option<WebSocketServerHandle>,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
    shared: Arc<Shared>,
    pipe: Arc<Mutex<Pipeline>>,
    // Kept alive for as long as the bridge runs.
    sub: Option<zenoh::pubsub::Subscriber<()>>,
    _requests: mpsc::SyncSender<Call>,
    // The SDK context of this bridge's channels and server, kept for as long as they run.
    _context: Arc<Context>,
}

impl Bridge {
    /// Starts serving `o.rig_id` from `session` on `o.host:o.port`.
    pub fn start(session: &zenoh::Session, o: BridgeOptions) -> Result<Self> {
        o.check()?;
        let keys = RigKeys::new(&o.rig_id)?;
        let context = Context::new();
        let meta = BTreeMap::from([("rig_id".to_string(), o.rig_id.clone())]);
        let proto = |ty: &str| Schema::new(ty, "protobuf", FILE_DESCRIPTOR_SET.to_vec());
        let build = |topic: &str, ty: &str| -> Result<Arc<RawChannel>> {
            ChannelBuilder::new(topic)
                .message_encoding("protobuf")
                .schema(proto(ty))
                .metadata(meta.clone())
                .context(&context)
                .build_raw()
                .map_err(|e| BridgeError::Foxglove {
                    what: format!("channel {topic}"),
                    reason: e.to_string(),
                })
        };
        let streams: Vec<Arc<RawChannel>> = display::STREAMS
            .iter()
            .map(|&(k, ty, _)| build(&display::stream_topic(k), ty))
            .collect::<Result<_>>()?;
        let orbits: Vec<Arc<RawChannel>> =
            display::ORBIT_TOPICS.iter().map(|t| build(t, "flywheel.v1.OrbitView")).collect::<Result<_>>()?;
        let events = ChannelBuilder::new(display::EVENT_LOG_TOPIC)
            .metadata(meta.clone())
            .context(&context)
            .build::<foxglove::messages::Log>();

        let (tx, rx) = mpsc::sync_channel::<Call>(16);
        let shared = Arc::new(Shared {
            received: display::STREAMS.iter().map(|_| AtomicU64::new(0)).collect(),
            unknown: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            tick_period_bits: AtomicU64::new(0),
            latency: Mutex::new(
                hdrhistogram::Histogram::new_with_bounds(1, 60_000_000, 3)
                    .expect("1 µs to 60 s at 3 digits is a valid range"),
            ),
            forwarded: AtomicU64::new(0),
            refused: AtomicU64::new(0),
        });
        let services = [FAULT_SERVICE, CONTROL_SERVICE].map(|name| {
            Service::builder(name, ServiceSchema::new(name)).handler(Forward {
                service: name,
                queue: tx.clone(),
                shared: shared.clone(),
            })
        });
        let info = std::collections::HashMap::from([
            ("rig_id".to_string(), o.rig_id.clone()),
            ("display_rate_hz".to_string(), o.display_rate_hz.to_string()),
            ("fault_injection".to_string(), if o.allow_inject { "allowed" } else { "refused" }.to_string()),
            (
                "fault_request_json".to_string(),
                r#"{"inject": "mb:all:power_loss", "at_s": 0.3} | {"clear": 3} | {"clear_all": true} | {"list": true}"#
                    .to_string(),
            ),
            (
                "control_request_json".to_string(),
                r#"{"reset": true} | {"pause": true} | {"resume": true} | {"set_speed_rev_per_min": 30000} | {"query": true}"#
                    .to_string(),
            ),
        ]);
        let server = WebSocketServer::new()
            .name(format!("flywheel-hil bridge for rig {}", o.rig_id))
            .bind(o.host.clone(), o.port)
            .context(&context)
            .capabilities([Capability::Services])
            .supported_encodings(["json", "protobuf"])
            .services(services)
            .server_info(info)
            .message_backlog_size(o.backlog)
            .start_blocking()
            .map_err(|e| BridgeError::Foxglove {
                what: format!("starting the Foxglove server on {}:{}", o.host, o.port),
                reason: e.to_string(),
            })?;

        let stop = Arc::new(AtomicBool::new(false));
        let prefix = format!("{}/", keys.all_samples().trim_end_matches("/**"));
        let pipe = Arc::new(Mutex::new(Pipeline {
            display: Display::new(o.display_rate_hz, o.trail_samples),
            published: vec![0; display::all_topics().len()],
            streams,
            orbits,
            events,
            last_warning: None,
        }));
        // zenoh runs every subscriber's callback of this process on its shared receive threads,
        // where the rig's own commands arrive when the bridge shares its process: the callback
        // only drops the fast samples the display will not show (a header decode) and queues the
        // rest for the bridge's thread, dropping (and counting) when that queue is full.
        let (work_tx, work_rx) = mpsc::sync_channel::<(usize, Vec<u8>)>(8192);
        let sub = {
            let shared = shared.clone();
            let gate: Vec<Decimator> =
                display::STREAMS.iter().map(|_| Decimator::new(o.display_rate_hz)).collect();
            let gate = Mutex::new(gate);
            session
                .declare_subscriber(keys.all_samples())
                .callback(move |s| {
                    let key = s.key_expr().as_str();
                    let tail = key.strip_prefix(&prefix).unwrap_or(key);
                    let Some(i) = display::STREAMS.iter().position(|&(k, _, _)| k == tail) else {
                        shared.unknown.fetch_add(1, Ordering::Relaxed);
                        return;
                    };
                    shared.received[i].fetch_add(1, Ordering::Relaxed);
                    let bytes = s.payload().to_bytes();
                    // The ground truth always goes on: every sample extends the orbit trails.
                    if display::STREAMS[i].2 && tail != "truth" {
                        let period = f64::from_bits(shared.tick_period_bits.load(Ordering::Relaxed));
                        let period = (period > 0.0).then_some(period);
                        match display::header_of(tail, &bytes, period) {
                            Ok(Some(h)) => {
                                let admit = gate.lock().is_ok_and(|mut g| g[i].admit(h.epoch, h.sim_time_s));
                                if !admit {
                                    return;
                                }
                            }
                            // A command before the description: its time is not known yet.
                            Ok(None) => return,
                            // Passed on so the display counts and names it.
                            Err(_) => {}
                        }
                    }
                    if work_tx.try_send((i, bytes.into_owned())).is_err() {
                        shared.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(|e| BridgeError::Subscribe { key: keys.all_samples(), reason: e.to_string() })?
        };
        let mut threads = Vec::new();

        // The rig's description: asked for until it answers (the bridge may start first).
        {
            let (session, key, stop, pipe) = (session.clone(), keys.describe(), stop.clone(), pipe.clone());
            let (rig_id, shared) = (o.rig_id.clone(), shared.clone());
            threads.push(std::thread::Builder::new().name("bridge-describe".into()).spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    if let Ok(d) = describe(&session, &key, Duration::from_millis(500)) {
                        match pipe.lock().map(|mut p| p.display.describe(&d)).unwrap_or(Ok(())) {
                            Ok(()) => shared
                                .tick_period_bits
                                .store((1.0 / d.tick_rate_hz).to_bits(), Ordering::Relaxed),
                            Err(e) => tracing::warn!("rig {rig_id}: {e}; no orbit views"),
                        }
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
            })?);
        }

        {
            let (pipe, shared, rig_id) = (pipe.clone(), shared.clone(), o.rig_id.clone());
            threads.push(std::thread::Builder::new().name("bridge".into()).spawn(move || {
                // Ends when the subscriber (the only sender) is dropped with the bridge.
                while let Ok((i, bytes)) = work_rx.recv() {
                    if let Ok(mut p) = pipe.lock() {
                        p.push(display::STREAMS[i].0, &bytes, &shared, &rig_id);
                    }
                }
            })?);
        }

        // Forwarded service calls wait for the rig on their own thread, never on the SDK's.
        {
            let (session, keys, timeout) = (session.clone(), keys.clone(), o.request_timeout);
            let allow = o.allow_inject;
            let shared = shared.clone();
            threads.push(
                std::thread::Builder::new()
                    .name("bridge-requests".into())
                    .spawn(move || services::answer(&session, &keys, &rx, allow, timeout, &shared))?,
            );
        }
        Ok(Self {
            server: Some(server),
            stop,
            threads,
            shared,
            pipe,
            sub: Some(sub),
            _requests: tx,
            _context: context,
        })
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.server.as_ref().map_or(0, |s| s.port())
    }

    /// What the bridge has done so far.
    pub fn report(&self) -> BridgeReport {
        let mut r = BridgeReport::default();
        for (i, &(k, _, _)) in display::STREAMS.iter().enumerate() {
            r.received.insert(k.to_string(), self.shared.received[i].load(Ordering::Relaxed));
        }
        r.dropped = self.shared.dropped.load(Ordering::Relaxed);
        if let Ok(p) = self.pipe.lock() {
            for (i, (t, _)) in display::all_topics().into_iter().enumerate() {
                r.published.insert(t, p.published[i]);
            }
            r.rejected = p.display.rejected + self.shared.unknown.load(Ordering::Relaxed);
            r.described = p.display.clearance_um().is_some();
        }
        let h = self.shared.latency.lock().expect("bridge latency");
        if !h.is_empty() {
            r.publish_to_log_p50_us = h.value_at_quantile(0.5) as f64;
            r.publish_to_log_p99_us = h.value_at_quantile(0.99) as f64;
        }
        r.requests_forwarded = self.shared.forwarded.load(Ordering::Relaxed);
        r.requests_refused = self.shared.refused.load(Ordering::Relaxed);
        r.viewers = self.server.as_ref().map_or(0, |s| s.client_count());
        r
    }

    /// Stops the server and the bridge's threads; returns the final report.
    pub fn stop(mut self) -> BridgeReport {
        self.shutdown();
        self.report()
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Undeclaring the subscriber drops the only sender of the bridge thread's queue, which
        // ends that thread.
        if let Some(sub) = self.sub.take() {
            let _ = sub.undeclare().wait();
        }
        if let Some(s) = self.server.take() {
            // Detached, not waited for: a viewer that never reads would hold a wait forever.
            s.stop().detach_all();
        }
        // The request thread ends with the last sender (this struct's and the services').
        let threads = std::mem::take(&mut self.threads);
        for t in threads {
            if t.thread().name() != Some("bridge-requests") {
                let _ = t.join();
            }
        }
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The display state and the channels it logs to.
struct Pipeline {
    display: Display,
    /// Messages logged per topic ([`display::all_topics`] order).
    published: Vec<u64>,
    streams: Vec<Arc<RawChannel>>,
    orbits: Vec<Arc<RawChannel>>,
    events: foxglove::Channel<foxglove::messages::Log>,
    last_warning: Option<std::time::Instant>,
}

impl Pipeline {
    fn push(&mut self, tail: &str, bytes: &[u8], shared: &Shared, rig_id: &str) {
        let n = display::STREAMS.len();
        let is_fast = tail == "sample/fast";
        let Self { display, published, streams, orbits, events, .. } = self;
        let r = display.push(tail, bytes, |out| match out {
            Output::Stream { index, bytes } => {
                if is_fast {
                    record_latency(shared, bytes);
                }
                streams[index].log(bytes);
                published[index] += 1;
            }
            Output::Orbit { plane, view } => {
                orbits[plane].log(&view.to_wire());
                published[n + plane] += 1;
            }
            Output::Event(log) => {
                events.log(log);
                published[n + 2] += 1;
            }
        });
        if let Err(e) = r {
            // Monitoring data from elsewhere: counted, and named at most once a second.
            if self.last_warning.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                self.last_warning = Some(std::time::Instant::now());
                tracing::warn!("bridge for rig {rig_id}: {e}");
            }
        }
    }
}

fn record_latency(shared: &Shared, bytes: &[u8]) {
    let Ok(m) = pb::FastSample::from_wire(bytes) else { return };
    let Some(h) = m.header else { return };
    let now =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64);
    let us = ((now - h.wall_time_unix_ns) / 1000).max(1) as u64;
    if let Ok(mut l) = shared.latency.lock() {
        let _ = l.record(us.min(60_000_000));
    }
}

/// The rig's description, asked once.
pub fn describe(session: &zenoh::Session, key: &str, timeout: Duration) -> Result<pb::RigDescription> {
    let bytes = crate::transport::node::ask(session, key, None, timeout)?;
    Ok(pb::RigDescription::from_wire(bytes.as_slice())?)
}
