//! Recording a rig's streams to MCAP, and converting a recording to CSV.
//!
//! Every message of `flywheel/v1/<rig>/**` is written as it arrived, on the display topic of its
//! stream (`/flywheel/<key tail>`, the rig id in the channel's metadata and in a `rig` metadata
//! record), with the contract's FileDescriptorSet embedded as a `protobuf` schema (the encoding
//! Foxglove and PlotJuggler read). The display helpers of [`crate::view::display`] (orbit views
//! and the event log) are written beside them at the display rate, so the layout in
//! `tools/foxglove/` shows a recording as it shows the live bridge. The subscriber queues samples to a writer thread, so
//! file I/O never runs on zenoh's threads; log time is the arrival wall time, publish time the
//! sender's header time where the message has one.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use serde::Serialize;
use zenoh::Wait;

use crate::transport::codec::{CodecError, Wire};
use crate::transport::{keys::RigKeys, pb, FILE_DESCRIPTOR_SET};

/// Why a recording or a conversion failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{what} {path}: {source}")]
    Io { what: &'static str, path: String, source: std::io::Error },
    #[error("{what}: {source}")]
    Mcap { what: String, source: mcap::McapError },
    #[error("{path}: {source}")]
    Csv { path: String, source: csv::Error },
    #[error("subscribing to {key}: {reason}")]
    Subscribe { key: String, reason: String },
    #[error(transparent)]
    Keys(#[from] crate::transport::keys::IdError),
    #[error(transparent)]
    Decode(#[from] CodecError),
    #[error("a message on {topic}: {source}")]
    Message { topic: String, source: Box<RecordError> },
    #[error("no CSV layout for message type {0}")]
    NoLayout(String),
    #[error("{path}: a message on {topic} has {got} columns, the first had {expected}")]
    Columns { path: String, topic: String, got: usize, expected: usize },
    #[error("the recorder thread: {0}")]
    Thread(String),
}

pub type Result<T, E = RecordError> = std::result::Result<T, E>;

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> RecordError + 'a {
    move |source| RecordError::Io { what, path: path.display().to_string(), source }
}

fn mcap_err(what: impl Into<String>) -> impl FnOnce(mcap::McapError) -> RecordError {
    let what = what.into();
    move |source| RecordError::Mcap { what, source }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> RecordError + '_ {
    move |source| RecordError::Csv { path: path.display().to_string(), source }
}

/// The protobuf message carried under each key (the part after `flywheel/v1/<rig>/`).
pub fn message_type(key_tail: &str) -> Option<&'static str> {
    crate::view::display::STREAMS.iter().find(|&&(k, _, _)| k == key_tail).map(|&(_, ty, _)| ty)
}

/// Rate of the display helpers written into a recording [per simulated second].
pub const DISPLAY_RATE_HZ: f64 = 200.0;
/// Ground-truth samples of orbit trail in each recorded orbit view.
pub const TRAIL_SAMPLES: usize = 100;

/// What a recording holds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RecordingStats {
    /// The files written, in order (one unless the recording was split).
    pub files: Vec<PathBuf>,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages on keys that carry no known message type (not written).
    pub skipped: u64,
}

/// When a recording moves on to its next file, so that a soak of hours never fills the disk with
/// one file nobody can open (and old parts can be deleted while it runs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Split {
    /// Move on once a file holds this many bytes of messages.
    pub max_bytes: Option<u64>,
    /// Move on once a file spans this many wall-clock seconds.
    pub max_seconds: Option<f64>,
}

/// Bytes of messages per MCAP chunk.
const CHUNK_BYTES: u64 = 64 * 1024;

/// The MCAP file being written, and its successors when split: `path` itself when not split,
/// `<stem>-0000.mcap`, `<stem>-0001.mcap`, … when split.
struct Files {
    path: PathBuf,
    split: Split,
    index: u32,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    bytes: u64,
    opened: std::time::Instant,
}

impl Files {
    fn name(path: &Path, split: Split, index: u32) -> PathBuf {
        if split == Split::default() {
            return path.to_path_buf();
        }
        let stem =
            path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into());
        path.with_file_name(format!("{stem}-{index:04}.mcap"))
    }

    fn open(path: &Path) -> Result<mcap::Writer<BufWriter<File>>> {
        let file = File::create(path).map_err(io("creating", path))?;
        // Uncompressed chunks: nothing to build in C, and every MCAP reader opens them. Small
        // ones, so that a recorder killed mid-write loses at most the chunk it was filling (about
        // 40 ms of a 10 kHz rig's streams): every chunk before the cut reads back.
        mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .create(BufWriter::new(file))
            .map_err(mcap_err(format!("starting {}", path.display())))
    }

    fn new(path: &Path, split: Split, stats: &mut RecordingStats) -> Result<Self> {
        let first = Self::name(path, split, 0);
        let writer = Self::open(&first)?;
        stats.files.push(first);
        Ok(Self {
            path: path.to_path_buf(),
            split,
            index: 0,
            writer,
            channels: HashMap::new(),
            bytes: 0,
            opened: std::time::Instant::now(),
        })
    }

    /// Starts the next file if the current one is full or old enough.
    fn rotate_if_due(&mut self, stats: &mut RecordingStats) -> Result<()> {
        let full = self.split.max_bytes.is_some_and(|b| self.bytes >= b);
        let old = self.split.max_seconds.is_some_and(|t| self.opened.elapsed().as_secs_f64() >= t);
        if !(full || old) {
            return Ok(());
        }
        self.writer.finish().map_err(mcap_err("finishing an MCAP part"))?;
        self.index += 1;
        let next = Self::name(&self.path, self.split, self.index);
        self.writer = Self::open(&next)?;
        stats.files.push(next);
        self.channels.clear();
        self.bytes = 0;
        self.opened = std::time::Instant::now();
        Ok(())
    }

    /// Writes one message, first starting the next file when this one is due: checked before
    /// every message (a derived one too), so a part overruns its limit by one message and its
    /// schema at most.
    fn write(
        &mut self,
        stats: &mut RecordingStats,
        topic: &str,
        schema: (&str, &[u8]),
        rig_id: &str,
        header: mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<()> {
        self.rotate_if_due(stats)?;
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                // Each file carries its own schemas, channels and rig record, so every part opens
                // alone.
                if self.channels.is_empty() {
                    let rig = BTreeMap::from([("rig_id".to_string(), rig_id.to_string())]);
                    self.writer
                        .write_metadata(&mcap::records::Metadata { name: "rig".into(), metadata: rig })
                        .map_err(mcap_err("writing the rig record"))?;
                }
                let (name, fds) = schema;
                let sid =
                    self.writer.add_schema(name, "protobuf", fds).map_err(mcap_err("adding a schema"))?;
                let meta = BTreeMap::from([("rig_id".to_string(), rig_id.to_string())]);
                let id = self
                    .writer
                    .add_channel(sid, topic, "protobuf", &meta)
                    .map_err(mcap_err(format!("adding channel {topic}")))?;
                self.channels.insert(topic.to_string(), id);
                // The schema goes into the data section and again into the summary.
                self.bytes += 2 * fds.len() as u64;
                id
            }
        };
        self.writer
            .write_to_known_channel(&mcap::records::MessageHeader { channel_id: id, ..header }, data)
            .map_err(mcap_err(format!("writing a message on {topic}")))?;
        // The message record (31 bytes of header) and its entry in the chunk's index (16).
        self.bytes += data.len() as u64 + 47;
        Ok(())
    }
}

/// A recorder running in the background.
pub struct Recorder {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Result<RecordingStats>>,
}

impl Recorder {
    /// Subscribes to every stream of `rig_id` on `session` and writes them to `path`.
    pub fn start(session: &zenoh::Session, rig_id: &str, path: &Path) -> Result<Self> {
        Self::start_split(session, rig_id, path, Split::default())
    }

    /// [`Recorder::start`], moving on to a new file as `split` says.
    pub fn start_split(session: &zenoh::Session, rig_id: &str, path: &Path, split: Split) -> Result<Self> {
        let keys = RigKeys::new(rig_id)?;
        let prefix = format!("{}/", keys.all_samples().trim_end_matches("/**"));
        let mut stats = RecordingStats::default();
        let mut files = Files::new(path, split, &mut stats)?;
        // At 10–20 kHz the fast stream alone is 10–20 thousand messages a second: the queue holds
        // seconds of them so a slow disk never backs up into zenoh.
        let sub = session
            .declare_subscriber(keys.all_samples())
            .with(zenoh::handlers::FifoChannel::new(200_000))
            .wait()
            .map_err(|e| RecordError::Subscribe { key: keys.all_samples(), reason: e.to_string() })?;
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let (session, describe_key, rig) = (session.clone(), keys.describe(), rig_id.to_string());
        let thread = std::thread::Builder::new().name("recorder".into()).spawn(move || {
            use crate::view::display::{self, Display, Output, ORBIT_TOPICS};
            let log_schema = <foxglove::messages::Log as foxglove::Encode>::get_schema()
                .ok_or(RecordError::NoLayout("foxglove.Log (no schema)".into()))?;
            let mut display = Display::new(DISPLAY_RATE_HZ, TRAIL_SAMPLES);
            let mut last_describe: Option<std::time::Instant> = None;
            let mut sequence = 0u32;
            let mut derived: Vec<(&'static str, bool, Vec<u8>)> = Vec::new();
            let mut write = |s: zenoh::sample::Sample, stats: &mut RecordingStats| -> Result<()> {
                let key = s.key_expr().as_str();
                let tail = key.strip_prefix(&prefix).unwrap_or(key);
                let Some(ty) = message_type(tail) else {
                    stats.skipped += 1;
                    return Ok(());
                };
                // The orbit views need the catcher clearances: asked of the rig (at most once a
                // second) until it answers; the recorder may start before the rig.
                if display.clearance_um().is_none()
                    && last_describe.is_none_or(|t| t.elapsed().as_secs_f64() > 1.0)
                {
                    last_describe = Some(std::time::Instant::now());
                    if let Ok(d) =
                        crate::view::bridge::describe(&session, &describe_key, Duration::from_millis(200))
                    {
                        if let Err(e) = display.describe(&d) {
                            tracing::warn!("recorder: {e}; no orbit views");
                        }
                    }
                }
                let data = s.payload().to_bytes();
                let now = wall_ns();
                let publish = header_wall_ns(ty, &data).unwrap_or(now);
                let header = |sequence: &mut u32| {
                    *sequence = sequence.wrapping_add(1);
                    mcap::records::MessageHeader {
                        channel_id: 0,
                        sequence: *sequence,
                        log_time: now,
                        publish_time: publish,
                    }
                };
                let topic = display::stream_topic(tail);
                files.write(stats, &topic, (ty, FILE_DESCRIPTOR_SET), &rig, header(&mut sequence), &data)?;
                *stats.messages.entry(topic).or_default() += 1;
                derived.clear();
                // A message the display cannot use is still recorded as it came.
                let _ = display.push(tail, &data, |out| match out {
                    Output::Stream { .. } => {}
                    Output::Orbit { plane, view } => {
                        derived.push((ORBIT_TOPICS[plane], true, view.to_wire()))
                    }
                    Output::Event(log) => derived.push((display::EVENT_LOG_TOPIC, false, log.to_wire())),
                });
                for (topic, orbit, bytes) in derived.drain(..) {
                    let schema = if orbit {
                        ("flywheel.v1.OrbitView", FILE_DESCRIPTOR_SET)
                    } else {
                        (log_schema.name.as_str(), log_schema.data.as_ref())
                    };
                    files.write(stats, topic, schema, &rig, header(&mut sequence), &bytes)?;
                    *stats.messages.entry(topic.to_string()).or_default() += 1;
                }
                Ok(())
            };
            // The stop flag is checked on every message: a live rig never pauses long enough for
            // a quiet spell to end the recording.
            while !stop2.load(Ordering::Relaxed) {
                match sub.recv_timeout(Duration::from_millis(50)) {
                    Ok(Some(s)) => write(s, &mut stats)?,
                    Ok(None) => {}
                    Err(_) => break,
                }
            }
            // What was queued when the recording stopped belongs to it; bounded, because a live
            // rig keeps publishing.
            let until = std::time::Instant::now() + Duration::from_millis(500);
            while std::time::Instant::now() < until {
                match sub.try_recv() {
                    Ok(Some(s)) => write(s, &mut stats)?,
                    _ => break,
                }
            }
            files.writer.finish().map_err(mcap_err("finishing the MCAP file"))?;
            Ok(stats)
        });
        let thread = thread.map_err(|e| RecordError::Thread(format!("cannot start it: {e}")))?;
        Ok(Self { stop, thread })
    }

    /// Stops recording and closes the file.
    pub fn finish(self) -> Result<RecordingStats> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().map_err(|_| RecordError::Thread("it panicked".into()))?
    }
}

fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The sender's wall-clock stamp of a message that has a header.
fn header_wall_ns(ty: &str, data: &[u8]) -> Option<u64> {
    let h = match ty {
        "flywheel.v1.FastSample" => pb::FastSample::from_wire(data).ok()?.header,
        "flywheel.v1.GroundTruth" => pb::GroundTruth::from_wire(data).ok()?.header,
        "flywheel.v1.RigStatus" => pb::RigStatus::from_wire(data).ok()?.header,
        "flywheel.v1.ThermocoupleSample" => pb::ThermocoupleSample::from_wire(data).ok()?.header,
        "flywheel.v1.RigEvent" => pb::RigEvent::from_wire(data).ok()?.header,
        _ => None,
    }?;
    u64::try_from(h.wall_time_unix_ns).ok()
}

/// One CSV row: column names and values of a decoded message.
struct Row {
    names: Vec<String>,
    values: Vec<String>,
}

impl Row {
    fn new() -> Self {
        Self { names: Vec::new(), values: Vec::new() }
    }
    fn push(&mut self, name: &str, v: impl ToString) {
        self.names.push(name.to_string());
        self.values.push(v.to_string());
    }
    fn list<T: ToString>(&mut self, name: &str, v: &[T]) {
        for (i, x) in v.iter().enumerate() {
            self.push(&format!("{name}_{i}"), x.to_string());
        }
    }
    fn header(&mut self, h: &Option<pb::Header>) {
        let h = h.clone().unwrap_or_default();
        self.push("tick", h.tick);
        self.push("sim_time_s", h.sim_time_s);
        self.push("wall_time_unix_ns", h.wall_time_unix_ns);
    }
}

/// Flattens one message of a known type into a row.
fn row(ty: &str, data: &[u8]) -> Result<Row> {
    let mut r = Row::new();
    match ty {
        "flywheel.v1.FastSample" => {
            let m = pb::FastSample::from_wire(data)?;
            r.header(&m.header);
            r.list("probe_v", &m.probe_v);
            r.list("coil_current_a", &m.coil_current_a);
            r.push("speed_rev_per_min", m.speed_rev_per_min);
            r.push("keyphasor", m.keyphasor);
        }
        "flywheel.v1.GroundTruth" => {
            let m = pb::GroundTruth::from_wire(data)?;
            r.header(&m.header);
            r.list("probe_true_um", &m.probe_true_um);
            r.list("speed_rev_per_min", &m.speed_rev_per_min);
            r.list("contact_force_n", &m.contact_force_n);
            r.list("contact", &m.contact);
            r.push("whirl_rev_per_min", m.whirl_rev_per_min);
            r.list("node_temperature_c", &m.node_temperature_c);
            r.list("coil_current_a", &m.coil_current_a);
            r.push("active_fault_ids", format!("{:?}", m.active_fault_ids).replace(',', ";"));
            r.list("catcher_orbit_um", &m.catcher_orbit_um);
            r.push("whirl_top_rev_per_min", m.whirl_top_rev_per_min);
        }
        "flywheel.v1.ThermocoupleSample" => {
            let m = pb::ThermocoupleSample::from_wire(data)?;
            r.header(&m.header);
            r.list("temperature_c", &m.temperature_c);
            r.list("valid", &m.valid);
        }
        "flywheel.v1.RigStatus" => {
            let m = pb::RigStatus::from_wire(data)?;
            r.header(&m.header);
            r.push("overruns", m.overruns);
            r.push("overruns_rig", m.overruns_rig);
            r.push("tet_p50_us", m.tet_p50_us);
            r.push("tet_p99_us", m.tet_p99_us);
            r.push("tet_max_us", m.tet_max_us);
            r.push("round_trip_p50_us", m.round_trip_p50_us);
            r.push("round_trip_p99_us", m.round_trip_p99_us);
            r.push("achieved_rate_hz", m.achieved_rate_hz);
            r.push("missed_commands", m.missed_commands);
            r.push("rejected_messages", m.rejected_messages);
            r.push("watchdog_fired", m.watchdog_fired);
        }
        "flywheel.v1.RigEvent" => {
            let m = pb::RigEvent::from_wire(data)?;
            r.header(&m.header);
            r.push("kind", m.kind);
            r.push("detail_json", m.detail_json);
        }
        "flywheel.v1.Command" => {
            let m = pb::Command::from_wire(data)?;
            r.push("controller_id", m.controller_id);
            r.push("answers_tick", m.answers_tick);
            r.list("control_current_a", &m.control_current_a);
        }
        "flywheel.v1.Alarm" => {
            let m = pb::Alarm::from_wire(data)?;
            r.push("detector_id", m.detector_id);
            r.push("tick", m.tick);
            r.push("epoch", m.epoch);
            r.push("fault_class", m.fault_class);
            r.push("location", m.location);
            r.push("confidence", m.confidence);
        }
        other => return Err(RecordError::NoLayout(other.to_string())),
    }
    Ok(r)
}

/// What reading one recorded file through found.
#[derive(Debug, Clone, Serialize)]
pub struct PartCheck {
    pub path: PathBuf,
    pub bytes: u64,
    /// Messages read (up to the cut, in a truncated file).
    pub messages: u64,
    /// The file was finished: every message reads and its summary and footer are there.
    pub complete: bool,
    /// Why reading stopped early, in a truncated file.
    pub truncated: Option<String>,
}

/// Reads the recording `path` through. A finished file (the recorder closed it, or moved on to the
/// next part) reads whole, with its summary; one cut short — the recorder killed mid-write —
/// reads up to the cut: its messages before it are recovered (`--to-csv` converts them) and it is
/// reported truncated. A file that is not MCAP at all is an error.
pub fn check_part(path: &Path) -> Result<PartCheck> {
    let bytes = std::fs::read(path).map_err(io("reading", path))?;
    let mut check = PartCheck {
        path: path.to_path_buf(),
        bytes: bytes.len() as u64,
        messages: 0,
        complete: false,
        truncated: None,
    };
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(mcap_err(format!("{} is not an MCAP file", path.display())))?;
    for m in stream {
        match m {
            Ok(_) => check.messages += 1,
            Err(e) => {
                check.truncated = Some(e.to_string());
                break;
            }
        }
    }
    let summary = mcap::Summary::read(&bytes);
    check.complete = check.truncated.is_none() && matches!(summary, Ok(Some(_)));
    if !check.complete && check.truncated.is_none() {
        check.truncated =
            Some(summary.err().map_or("no summary or footer".into(), |e| format!("no summary: {e}")));
    }
    Ok(check)
}

/// Converts a recording to one CSV per topic in `out_dir` (`sample_fast.csv`, `truth.csv`, …);
/// returns the files written with their row counts.
pub fn mcap_to_csv(mcap_path: &Path, out_dir: &Path) -> Result<Vec<(PathBuf, u64)>> {
    let bytes = std::fs::read(mcap_path).map_err(io("reading", mcap_path))?;
    std::fs::create_dir_all(out_dir).map_err(io("creating", out_dir))?;
    let mut writers: BTreeMap<String, (csv::Writer<File>, PathBuf, u64, usize)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes)
        .map_err(mcap_err(format!("{} is not an MCAP file", mcap_path.display())))?
    {
        let m = match m {
            Ok(m) => m,
            // A file cut short (the recorder was killed): what came before the cut is converted.
            Err(e) if !matches!(mcap::Summary::read(&bytes), Ok(Some(_))) => {
                tracing::warn!("{} is truncated ({e}): converted up to the cut", mcap_path.display());
                break;
            }
            Err(e) => return Err(mcap_err(format!("reading {}", mcap_path.display()))(e)),
        };
        let Some(schema) = m.channel.schema.as_ref() else { continue };
        // The display helpers are derived from the streams beside them: nothing new for a CSV.
        if m.channel.topic.starts_with("/flywheel/display/") {
            continue;
        }
        let r = row(&schema.name, &m.data)
            .map_err(|e| RecordError::Message { topic: m.channel.topic.clone(), source: Box::new(e) })?;
        let topic = m.channel.topic.clone();
        if !writers.contains_key(&topic) {
            let tail = topic.strip_prefix("/flywheel/").unwrap_or(topic.trim_start_matches('/'));
            let path = out_dir.join(format!("{}.csv", tail.replace('/', "_")));
            let mut w = csv::Writer::from_path(&path).map_err(csv_err(&path))?;
            let mut head = vec!["log_time_ns".to_string()];
            head.extend(r.names.iter().cloned());
            w.write_record(&head).map_err(csv_err(&path))?;
            writers.insert(topic.clone(), (w, path, 0, r.names.len()));
        }
        let (w, path, n, width) = writers.get_mut(&topic).expect("inserted above");
        if r.values.len() != *width {
            return Err(RecordError::Columns {
                path: path.display().to_string(),
                topic,
                got: r.values.len(),
                expected: *width,
            });
        }
        let mut rec = vec![m.log_time.to_string()];
        rec.extend(r.values);
        w.write_record(&rec).map_err(csv_err(path))?;
        *n += 1;
    }
    let mut out = Vec::new();
    for (_, (mut w, path, n, _)) in writers {
        w.flush().map_err(io("writing", &path))?;
        out.push((path, n));
    }
    Ok(out)
}
