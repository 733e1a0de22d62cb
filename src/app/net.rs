//! The network jobs: `serve`, `demo`, the controller, and the tools' bodies (fault injector,
//! recorder, MCAP → CSV, status view). The binaries in `tools/` are thin wrappers over these.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use crate::transport::codec::Wire;
use anyhow::{bail, Context, Result};
use zenoh::Wait;

use super::{write_drop_outputs, RigSource};
use crate::config;
use crate::rig::controller::{Controller, ReferenceController};
use crate::rig::faults::parse_fault;
use crate::rig::LoopMode;
pub use crate::transport::service::OnControllerLost;
use crate::transport::service::{self, RtOptions, ServiceOptions};
use crate::transport::{keys::RigKeys, node, pb};

/// How a participant joins zenoh.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ZenohArgs {
    /// A zenoh JSON5 configuration file (client of a router, TLS, access control, …). Without it:
    /// a peer on loopback with multicast scouting off.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// zenoh endpoints to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Join as a zenoh client of what --connect (or the config file) names. A peer routes for
    /// its clients but not between other peers: an observer (bridge, recorder, status) that is a
    /// client of the rig sees every participant's messages, the controller's commands included.
    #[arg(long)]
    pub client: bool,
}

impl ZenohArgs {
    /// For a job that runs the rig and other participants itself: the rig's arguments (with no
    /// endpoint given, it listens on a free loopback port) and the others' (they connect to the
    /// rig). A zenoh config file or explicit endpoints are used as given.
    pub fn hub_and_peer(&self) -> Result<(ZenohArgs, ZenohArgs)> {
        let mut rig = self.clone();
        if self.zenoh_config.is_none() && self.listen.is_empty() && self.connect.is_empty() {
            let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
            rig.listen = vec![format!("tcp/127.0.0.1:{port}")];
        }
        let mut peer = self.clone();
        if self.zenoh_config.is_none() && self.connect.is_empty() {
            (peer.listen, peer.connect) = (Vec::new(), rig.listen.clone());
        }
        Ok((rig, peer))
    }

    /// Opens the session these arguments describe; `--listen`/`--connect` add to a file's
    /// endpoints.
    pub fn open(&self) -> Result<zenoh::Session> {
        let mut c = match &self.zenoh_config {
            Some(p) => zenoh::Config::from_file(p)
                .map_err(|e| anyhow::anyhow!("--zenoh-config {}: {e}", p.display()))?,
            None if !self.client => {
                return Ok(node::open(node::loopback_config(&self.listen, &self.connect)?)?)
            }
            None if self.connect.is_empty() => {
                bail!("--client needs --connect (or a --zenoh-config naming where to connect)")
            }
            None => node::loopback_config(&[], &[])?,
        };
        if self.client {
            c.insert_json5("mode", "\"client\"").map_err(|e| anyhow::anyhow!("--client: {e}"))?;
            // An observer may start before the rig: it keeps trying to connect for 30 s.
            c.insert_json5("connect/timeout_ms", "30000").map_err(|e| anyhow::anyhow!("--client: {e}"))?;
        }
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.listen.is_empty() {
            c.insert_json5("listen/endpoints", &json(&self.listen))
                .map_err(|e| anyhow::anyhow!("--listen: {e}"))?;
        }
        if !self.connect.is_empty() {
            c.insert_json5("connect/endpoints", &json(&self.connect))
                .map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
        }
        Ok(node::open(c)?)
    }
}

/// The loop's real-time host settings on the command line.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct RtArgs {
    /// Pin the rig's loop thread to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Run the loop thread SCHED_FIFO at this priority (1–99); a warning where not permitted.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// Lock the process's memory (mlockall); a warning where not permitted.
    #[arg(long)]
    pub lock_memory: bool,
    /// The last part of every wait the loop spends polling instead of in an OS wait [µs]:
    /// polling keeps ticks on time on a host with a core to spare; on a small shared machine
    /// an OS wait leaves the core to the controller (docs/performance.md).
    #[arg(long, default_value_t = 150.0)]
    pub poll_slack_us: f64,
}

impl RtArgs {
    fn options(&self) -> Result<RtOptions> {
        if let Some(p) = self.fifo_priority {
            if !(1..=99).contains(&p) {
                bail!("--fifo-priority {p}: must be within 1..=99");
            }
        }
        Ok(RtOptions { cpu: self.cpu, fifo_priority: self.fifo_priority, lock_memory: self.lock_memory })
    }
}

/// What `serve` is asked to do.
pub struct ServeArgs<'a> {
    pub rig_id: &'a str,
    pub mode: Option<LoopMode>,
    pub controller_id: &'a str,
    pub speed: f64,
    pub duration_s: Option<f64>,
    pub command_timeout_s: f64,
    pub arm_timeout_s: f64,
    pub on_controller_lost: OnControllerLost,
    pub fail_at_s: Option<f64>,
    pub faults: &'a [String],
    pub state_out: Option<&'a Path>,
    pub rt: &'a RtArgs,
    pub view: &'a ViewArgs,
}

fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        bail!("{name} {v}: must be a positive number of seconds")
    }
}

/// Builds the service options shared by `serve` and `demo`.
fn options(
    rig_id: &str,
    mode: LoopMode,
    tick_rate_hz: f64,
    duration_s: Option<f64>,
    fail_at_s: Option<f64>,
    faults: &[String],
    rt: &RtArgs,
) -> Result<ServiceOptions> {
    let mut o = ServiceOptions::new(rig_id, mode, tick_rate_hz);
    if let Some(d) = duration_s {
        o.ticks = Some((positive("--duration", d)? * tick_rate_hz).round() as u64);
        o.run_end_s = Some(d);
    }
    let mut specs: Vec<String> = fail_at_s.map(|t| format!("mb:all:power_loss@{t}")).into_iter().collect();
    specs.extend(faults.iter().cloned());
    o.faults = specs.iter().map(|s| parse_fault(s)).collect::<Result<_, _>>()?;
    o.rt = rt.options()?;
    if !(rt.poll_slack_us.is_finite() && (0.0..=10_000.0).contains(&rt.poll_slack_us)) {
        bail!("--poll-slack-us {}: must be within 0..=10000", rt.poll_slack_us);
    }
    o.poll_slack = Duration::from_secs_f64(rt.poll_slack_us * 1e-6);
    Ok(o)
}

/// `flywheel-hil serve`: the rig on zenoh until `--duration` (or forever); prints the report.
pub fn serve_job(src: &RigSource, z: &ZenohArgs, a: ServeArgs<'_>) -> Result<()> {
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let params = config::with_case(&params, "I-3", &src.set)?;
    let mode = a.mode.unwrap_or(cfg.mode);
    let mut o = options(a.rig_id, mode, cfg.tick_rate_hz, a.duration_s, a.fail_at_s, a.faults, a.rt)?;
    o.lockstep_timeout = Duration::from_secs_f64(positive("--command-timeout", a.command_timeout_s)?);
    o.arm_timeout = Duration::from_secs_f64(positive("--arm-timeout", a.arm_timeout_s)?);
    o.controller_id = a.controller_id.to_string();
    o.on_controller_lost = a.on_controller_lost;
    o.speed = positive("--speed", a.speed)?;
    let session = z.open()?;
    let handle = service::start(params, cfg, &session, o)?;
    let _view = a.view.start(&session, a.rig_id)?;
    let out = handle.join()?;
    if let Some(p) = a.state_out {
        let hex: String = out.rig.integrator.y.iter().map(|v| format!("{:016x}", v.to_bits())).collect();
        std::fs::write(p, hex + "\n").with_context(|| format!("writing {}", p.display()))?;
    }
    out!("{}", serde_json::to_string_pretty(&out.report)?);
    match out.physics_error {
        Some(e) => bail!("the rig stopped: {e}"),
        None => Ok(()),
    }
}

/// The reference controller as a zenoh participant: `flywheel-hil controller` and the
/// `reference-controller` tool.
#[derive(clap::Args, Debug, Clone)]
pub struct ControllerArgs {
    #[arg(long, default_value = "rig-1")]
    pub rig_id: String,
    #[arg(long, default_value = "reference")]
    pub controller_id: String,
    /// Stop after this many seconds of wall time (runs until killed without it).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Answer ticks up to this one, then exit without answering (a controller that dies).
    #[arg(long)]
    pub exit_after_tick: Option<u64>,
    /// Rig config the gains come from (the bundled one when absent).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl ControllerArgs {
    /// Answers every fast sample of the rig until the duration ends.
    pub fn run(&self) -> Result<()> {
        let (_, cfg) = config::load_rig(self.config.as_deref(), &self.set)?;
        let session = self.zenoh.open()?;
        let ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        let (rig, id) = (&self.rig_id, &self.controller_id);
        let on_rig = rig_presence_line(format!("controller `{id}`"), rig.clone());
        let _guard = match self.exit_after_tick {
            Some(last) => {
                node::serve_controller_watching(&session, rig, id, DiesAfter { inner: ctl, last }, on_rig)?
            }
            None => node::serve_controller_watching(&session, rig, id, ctl, on_rig)?,
        };
        match self.duration {
            Some(d) => std::thread::sleep(Duration::from_secs_f64(positive("--duration", d)?)),
            None => loop {
                std::thread::sleep(Duration::from_secs(3600));
            },
        }
        Ok(())
    }
}

/// What `who` says on stderr when rig `rig`'s liveliness token goes, and when it is back: a
/// participant that notices the rig crashed (or the network lost it) says so at once.
fn rig_presence_line(who: String, rig: String) -> impl Fn(bool) + Send + Sync + 'static {
    let seen = std::sync::atomic::AtomicBool::new(false);
    let gone_at = std::sync::Mutex::new(None::<Instant>);
    move |up| {
        let mut g = gone_at.lock().unwrap_or_else(|e| e.into_inner());
        if !up {
            *g = Some(Instant::now());
            eprintln!("{who}: rig `{rig}` is gone (stopped, crashed or out of reach: its liveliness token was withdrawn)");
        } else if let Some(t) = g.take() {
            eprintln!("{who}: rig `{rig}` is back after {:.1} s", t.elapsed().as_secs_f64());
        } else if !seen.swap(true, std::sync::atomic::Ordering::Relaxed) {
            tracing::info!("{who}: rig `{rig}` is up");
        }
    }
}

/// A controller that exits the process on the first tick after `last`: a controller that dies
/// at a known point of the run, for tests of the rig's watchdog.
struct DiesAfter<C> {
    inner: C,
    last: u64,
}

impl<C: Controller> Controller for DiesAfter<C> {
    fn step(&mut self, obs: &crate::rig::controller::Observation) -> crate::rig::controller::Command {
        if obs.tick > self.last {
            eprintln!("controller: exiting at tick {} (--exit-after-tick {})", obs.tick, self.last);
            std::process::exit(0);
        }
        self.inner.step(obs)
    }
}

/// Kills a child process when dropped (the demo's controller).
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// What `demo` is asked to do.
pub struct DemoArgs<'a> {
    pub mode: LoopMode,
    pub speed: f64,
    pub duration_s: f64,
    pub fail_at_s: f64,
    pub out: &'a Path,
}

/// `flywheel-hil demo`: the rig (paced or real time) and the reference controller as separate
/// zenoh participants (the controller in its own process), recorded; the magnetic bearings fail
/// at `fail_at_s`; the run goes on through the drop; then the recording, the PIs, the rig's
/// statistics and the drop plots are written to `out`, and one line says what the run showed.
/// Fails (after writing everything) when the run was invalid, the rotor touched down before the
/// failure, or never after it.
pub fn demo_job(src: &RigSource, z: &ZenohArgs, d: DemoArgs<'_>, rt: &RtArgs, view: &ViewArgs) -> Result<()> {
    let DemoArgs { mode, speed, duration_s, fail_at_s, out } = d;
    positive("--duration", duration_s)?;
    positive("--speed", speed)?;
    view.options("demo")?;
    if !(fail_at_s.is_finite() && fail_at_s >= 0.0 && fail_at_s < duration_s) {
        bail!("--fail-at {fail_at_s}: must be a time within the run (0 ≤ t < --duration {duration_s})");
    }
    if !matches!(mode, LoopMode::Paced | LoopMode::Realtime) {
        bail!("--mode {}: the demo runs paced or realtime", crate::rig::runner::mode_name(mode));
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (params, cfg) = config::load_rig(src.config.as_deref(), &src.set)?;
    let params = config::with_case(&params, "I-3", &src.set)?;
    let rig_id = "demo";
    let (z_rig, z_peer) = z.hub_and_peer()?;
    let rig_session = z_rig.open()?;
    let recording = out.join("recording.mcap");
    // On the rig's session: zenoh peers do not route between other peers, so only the rig's
    // session sees the controller's commands.
    let recorder = crate::record::Recorder::start(&rig_session, rig_id, &recording)?;
    let _view = view.start(&rig_session, rig_id)?;

    let mut o = options(rig_id, mode, cfg.tick_rate_hz, Some(duration_s), Some(fail_at_s), &[], rt)?;
    o.keep_truth = true;
    o.speed = speed;
    // The controller runs in its own process; the rig arms once it has answered sample 0.
    let exe = std::env::current_exe().context("locating this executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["controller", "--rig-id", rig_id, "--controller-id", &o.controller_id]);
    if let Some(f) = &z_peer.zenoh_config {
        cmd.arg("--zenoh-config").arg(f);
    }
    for c in &z_peer.connect {
        cmd.args(["--connect", c]);
    }
    if let Some(c) = &src.config {
        cmd.arg("--config").arg(c);
    }
    for s in &src.set {
        cmd.args(["--set", s]);
    }
    let _controller =
        ChildGuard(cmd.stdout(Stdio::null()).spawn().context("starting the controller process")?);

    let handle = service::start(params, cfg.clone(), &rig_session, o)?;
    let output = handle.join()?;
    // Let the last messages reach the recorder before it closes the file.
    std::thread::sleep(Duration::from_millis(300));
    let stats = recorder.finish()?;
    drop(_controller);

    let rig = &output.rig;
    crate::output::write_json(&out.join("rig.json"), &output.report)?;
    crate::output::write_json(&out.join("events.json"), &rig.events)?;
    if let Some(e) = &output.physics_error {
        bail!("the rig stopped: {e} (rig.json and events.json are in {})", out.display());
    }
    write_drop_outputs(rig, &output.truth, out, output.report.wall_time_s, "demo drop")?;
    let r = &output.report;
    out!(
        "demo: {} ticks at {:.0} Hz in {:.2} s wall; TET p50 {:.1} µs p99 {:.1} µs; command round trip p50 {:.0} µs p99 {:.0} µs\n\
         recording: {} ({} messages)\nindices: {}\nrig statistics: {}\nplots: {}",
        r.ticks,
        r.tick_rate_hz,
        r.wall_time_s,
        r.tet_wall.p50_us,
        r.tet_wall.p99_us,
        r.round_trip.p50_us,
        r.round_trip.p99_us,
        recording.display(),
        stats.messages.values().sum::<u64>(),
        out.join("pis.json").display(),
        out.join("rig.json").display(),
        out.display(),
    );
    let v = verdict(r, fail_at_s);
    out!("{}", v.line);
    match v.failure {
        Some(why) => bail!("{why}"),
        None => Ok(()),
    }
}

/// What a demo run showed: one line, and the reason it does not show the failure's drop.
pub struct Verdict {
    pub line: String,
    pub failure: Option<String>,
}

/// Reads a rig run's report against its failure time.
pub fn verdict(r: &service::ServiceReport, fail_at_s: f64) -> Verdict {
    let o = r.levitated_max_orbit_um;
    let timing = format!(
        "mode {} (d = {}), real-time factor {:.2}, late commands {} of {}",
        r.mode, r.command_delay_ticks, r.realtime_factor, r.late_commands, r.commands_due
    );
    let contact = r.first_contact_s;
    let failure = if !r.valid {
        Some(format!(
            "The run was invalid ({}), so what it shows is not the failure's drop; `--mode paced` never misses a command.",
            r.invalid_reason.as_deref().unwrap_or("overload")
        ))
    } else if let Some(t) = contact.filter(|&t| t < fail_at_s) {
        Some(format!(
            "The rotor touched the catcher bearings at {t:.4} s, before the failure at {fail_at_s} s, so this run does not show the failure's drop."
        ))
    } else if contact.is_none() {
        Some(format!("The rotor never touched the catcher bearings after the failure at {fail_at_s} s."))
    } else {
        None
    };
    let line = match (contact, &failure) {
        (Some(t), None) => format!(
            "verdict: levitated until the failure at {fail_at_s} s (max orbit {:.1} µm top, {:.1} µm bottom); first contact {:.1} ms after it; {timing}",
            o.top,
            o.bottom,
            (t - fail_at_s) * 1e3
        ),
        _ => format!("verdict: NOT SHOWN; {timing}"),
    };
    Verdict { line, failure }
}

/// What the fault injector is asked to do.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum FaultAction {
    /// Inject a fault, now or at a simulated time: e.g. `inject mb:all:power_loss --at 0.3`,
    /// `inject side_load:top:x:444.82`, `inject sensor:probe.top_x:offset=0.5`.
    Inject {
        spec: String,
        /// Activation time [s] (simulated); now when absent.
        #[arg(long)]
        at: Option<f64>,
    },
    /// Clear the fault with this id.
    Clear { id: u32 },
    /// Clear every fault.
    ClearAll,
    /// List the rig's faults.
    List,
}

/// The fault injector's body: sends the request, prints the rig's acknowledgement and fault
/// table; fails when the rig refused the request.
pub fn fault_job(
    z: &ZenohArgs,
    rig_id: &str,
    action: &FaultAction,
    timeout_s: f64,
) -> Result<pb::FaultReply> {
    use pb::fault_request::{Action, Inject};
    let keys = RigKeys::new(rig_id)?;
    let action = match action {
        FaultAction::Inject { spec, at } => {
            // Checked here too, so a typo is named before anything goes on the network.
            parse_fault(spec)?;
            Action::Inject(Inject { spec: spec.clone(), at_s: *at })
        }
        FaultAction::Clear { id } => Action::Clear(*id),
        FaultAction::ClearAll => Action::ClearAll(true),
        FaultAction::List => Action::List(true),
    };
    let session = z.open()?;
    let req = pb::FaultRequest { action: Some(action) };
    let timeout = Duration::from_secs_f64(positive("--timeout", timeout_s)?);
    let bytes = node::ask(&session, &keys.fault(), Some(req.to_wire()), timeout)?;
    let reply = pb::FaultReply::from_wire(bytes.as_slice()).context("the rig's reply is not a FaultReply")?;
    if !reply.error.is_empty() {
        bail!("the rig refused: {}", reply.error);
    }
    if reply.acknowledged_id != 0 {
        out!("acknowledged: fault {}", reply.acknowledged_id);
    }
    out!("{:>4}  {:<10} {:>10}  fault", "id", "state", "at [s]");
    for f in &reply.faults {
        out!("{:>4}  {:<10} {:>10.4}  {}", f.id, f.state, f.at_s, f.fault_json);
    }
    Ok(reply)
}

/// Sends a rig-control request and returns the rig's reply.
pub fn control_job(
    z: &ZenohArgs,
    rig_id: &str,
    action: pb::rig_control::Action,
    timeout_s: f64,
) -> Result<pb::ControlReply> {
    let keys = RigKeys::new(rig_id)?;
    let session = z.open()?;
    let req = pb::RigControl { action: Some(action) };
    let timeout = Duration::from_secs_f64(positive("--timeout", timeout_s)?);
    let bytes = node::ask(&session, &keys.control(), Some(req.to_wire()), timeout)?;
    let reply =
        pb::ControlReply::from_wire(bytes.as_slice()).context("the rig's reply is not a ControlReply")?;
    if !reply.error.is_empty() {
        bail!("the rig refused: {}", reply.error);
    }
    Ok(reply)
}

/// The recorder's body: records `rig_id` to `path` for `duration_s` (or until killed), split
/// into parts as `split` says.
pub fn record_job(
    z: &ZenohArgs,
    rig_id: &str,
    path: &Path,
    duration_s: Option<f64>,
    split: crate::record::Split,
) -> Result<()> {
    let session = z.open()?;
    let rec = crate::record::Recorder::start_split(&session, rig_id, path, split)?;
    let _rig = node::watch_rig(&session, rig_id, rig_presence_line("recorder".into(), rig_id.into()))?;
    match duration_s {
        Some(d) => std::thread::sleep(Duration::from_secs_f64(positive("--duration", d)?)),
        None => loop {
            std::thread::sleep(Duration::from_secs(3600));
        },
    }
    let stats = rec.finish()?;
    out!("{}", serde_json::to_string_pretty(&stats)?);
    Ok(())
}

/// The status view's body: one line per status message of `rig_id`, `count` of them (or forever).
pub fn status_job(z: &ZenohArgs, rig_id: &str, count: Option<u64>, timeout_s: f64) -> Result<()> {
    let keys = RigKeys::new(rig_id)?;
    let session = z.open()?;
    let sub = session.declare_subscriber(keys.status()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let timeout = Duration::from_secs_f64(positive("--timeout", timeout_s)?);
    let mut seen = 0u64;
    out!(
        "{:>9} {:>9} {:>5} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7}  faults",
        "tick",
        "sim [s]",
        "RTF",
        "rate Hz",
        "overruns",
        "TETp50",
        "TETp99",
        "RTTp50",
        "RTTp99",
        "late",
        "reject"
    );
    while count.is_none_or(|n| seen < n) {
        let s = sub
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .ok_or_else(|| anyhow::anyhow!("no status from rig {rig_id} within {timeout_s} s"))?;
        let Ok(m) = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()) else {
            continue;
        };
        let h = m.header.unwrap_or_default();
        out!(
            "{:>9} {:>9.3} {:>5.2} {:>8.0} {:>9} {:>8.1} {:>8.1} {:>8.0} {:>8.0} {:>7} {:>7}  {:?}{}{}{}{}",
            h.tick,
            h.sim_time_s,
            m.realtime_factor,
            m.achieved_rate_hz,
            format!("{}/{}", m.overruns_rig, m.overruns),
            m.tet_p50_us,
            m.tet_p99_us,
            m.round_trip_p50_us,
            m.round_trip_p99_us,
            m.late_commands,
            m.rejected_messages,
            m.active_fault_ids,
            if m.watchdog_fired { " WATCHDOG" } else { "" },
            if m.paused { " PAUSED" } else { "" },
            if m.armed { "" } else { " NOT ARMED" },
            if m.valid { String::new() } else { format!(" INVALID: {}", m.invalid_reason) },
        );
        seen += 1;
    }
    Ok(())
}

/// The live Foxglove view, for `demo`, `serve` and the `foxglove-bridge` tool.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ViewArgs {
    /// Serve the rig to Foxglove over WebSocket on ADDR (127.0.0.1:8765 when given bare).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Let the Foxglove view inject faults and control the rig (refused without it).
    #[arg(long)]
    pub allow_inject: bool,
    /// With --allow-inject on an address other than loopback: accept that anyone who can reach
    /// the port may cut the magnets' power or reset the rig (the Foxglove WebSocket has no
    /// authentication). Refused without it.
    #[arg(long, requires = "allow_inject")]
    pub allow_remote_inject: bool,
    /// Rate of the fast display streams and orbit views [per simulated second].
    #[arg(long, default_value_t = 200.0)]
    pub display_hz: f64,
    /// Ground-truth samples of orbit trail in each orbit view.
    #[arg(long, default_value_t = 100)]
    pub trail: usize,
}

impl ViewArgs {
    /// The bridge's options for `rig_id`, when a view was asked for.
    pub fn options(&self, rig_id: &str) -> Result<Option<crate::view::bridge::BridgeOptions>> {
        let Some(addr) = &self.foxglove else { return Ok(None) };
        let (host, port) = parse_addr(addr)?;
        let o = crate::view::bridge::BridgeOptions {
            rig_id: rig_id.into(),
            host,
            port,
            display_rate_hz: self.display_hz,
            trail_samples: self.trail,
            allow_inject: self.allow_inject,
            allow_remote_inject: self.allow_remote_inject,
            ..Default::default()
        };
        o.check()?;
        Ok(Some(o))
    }

    /// Starts the bridge on `session` when a view was asked for, printing where to connect.
    pub fn start(
        &self,
        session: &zenoh::Session,
        rig_id: &str,
    ) -> Result<Option<crate::view::bridge::Bridge>> {
        let Some(o) = self.options(rig_id)? else { return Ok(None) };
        if let Some(w) = exposure_warning(&o) {
            eprintln!("{w}");
        }
        let b = crate::view::bridge::Bridge::start(session, o.clone())?;
        eprintln!(
            "foxglove: ws://{}:{} (Foxglove → Open connection → Foxglove WebSocket; layout tools/foxglove/flywheel-hil.json); fault injection {}",
            o.host,
            b.port(),
            if o.allow_inject { "allowed" } else { "refused (--allow-inject)" }
        );
        Ok(Some(b))
    }
}

/// What a bridge that lets anyone on the network change the rig says at start.
fn exposure_warning(o: &crate::view::bridge::BridgeOptions) -> Option<String> {
    o.remote_inject().then(|| {
        format!(
            "foxglove: WARNING: fault injection and rig control are open on {}:{}, which is not \
             loopback (--allow-remote-inject). The Foxglove WebSocket has no authentication: \
             anyone who can reach this port can cut the magnets' power, inject any fault, pause \
             or reset the rig. Serve on 127.0.0.1 and tunnel (ssh -L) unless the network is yours.",
            o.host, o.port
        )
    })
}

/// `HOST:PORT`, checked.
fn parse_addr(addr: &str) -> Result<(String, u16)> {
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| anyhow::anyhow!("--foxglove {addr}: expected HOST:PORT, e.g. 127.0.0.1:8765"))?;
    let port: u16 =
        port.parse().map_err(|_| anyhow::anyhow!("--foxglove {addr}: port `{port}` is not 0–65535"))?;
    if host.is_empty() {
        bail!("--foxglove {addr}: no host");
    }
    Ok((host.trim_matches(|c| c == '[' || c == ']').to_string(), port))
}

/// The `foxglove-bridge` tool's body: serves `rig_id` to Foxglove for `duration_s` (or until
/// killed), printing the bridge's report every `report_s` seconds.
pub fn bridge_job(
    z: &ZenohArgs,
    rig_id: &str,
    view: &ViewArgs,
    duration_s: Option<f64>,
    report_s: f64,
) -> Result<()> {
    let mut view = view.clone();
    view.foxglove.get_or_insert_with(|| "127.0.0.1:8765".into());
    let session = z.open()?;
    let bridge = view.start(&session, rig_id)?.expect("an address is set");
    let every = Duration::from_secs_f64(positive("--report-every", report_s)?);
    let end = duration_s
        .map(|d| positive("--duration", d).map(|d| Instant::now() + Duration::from_secs_f64(d)))
        .transpose()?;
    loop {
        let next = Instant::now() + every;
        let until = end.map_or(next, |e| e.min(next));
        std::thread::sleep(until.saturating_duration_since(Instant::now()));
        let r = bridge.report();
        eprintln!(
            "bridge: {} viewers, {} fast samples in, {} out; orbit views {}; publish→log p50 {:.0} µs p99 {:.0} µs; rejected {}; requests {} forwarded, {} refused{}",
            r.viewers,
            r.received.get("sample/fast").copied().unwrap_or(0),
            r.published.get("/flywheel/sample/fast").copied().unwrap_or(0),
            r.published.get("/flywheel/display/orbit_top").copied().unwrap_or(0),
            r.publish_to_log_p50_us,
            r.publish_to_log_p99_us,
            r.rejected,
            r.requests_forwarded,
            r.requests_refused,
            if r.described { "" } else { "; waiting for the rig's description" },
        );
        if end.is_some_and(|e| Instant::now() >= e) {
            break;
        }
    }
    out!("{}", serde_json::to_string_pretty(&bridge.stop())?);
    Ok(())
}

/// `foxglove-bridge --check ADDR`: connects to a bridge as a viewer, subscribes to every channel
/// for `seconds` of wall time and prints what it advertised and what arrived per topic. Fails
/// when nothing arrived.
pub fn check_job(addr: &str, seconds: f64, until: &[String]) -> Result<()> {
    use crate::view::viewer::{Got, Viewer};
    let (host, port) = parse_addr(addr)?;
    let until: Vec<(String, u64)> = until
        .iter()
        .map(|u| {
            let (t, n) =
                u.rsplit_once('=').with_context(|| format!("--check-until {u}: expected TOPIC=N"))?;
            let n = n.parse::<u64>().with_context(|| format!("--check-until {u}: N must be a count"))?;
            Ok((t.to_string(), n))
        })
        .collect::<Result<_>>()?;
    let v = Viewer::connect(&host, port, 1, 0, Duration::from_secs(10));
    let mut v = v.with_context(|| format!("--check {addr}"))?;
    let mut info: Vec<_> = v.info.iter().collect();
    info.sort();
    for (k, val) in info {
        out!("info {k}: {val}");
    }
    let topics: Vec<String> = v.channels.iter().map(|c| c.topic.clone()).collect();
    v.subscribe(&topics.iter().map(String::as_str).collect::<Vec<_>>())?;
    let mut counts: std::collections::BTreeMap<String, u64> = topics.iter().map(|t| (t.clone(), 0)).collect();
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(positive("--check-seconds", seconds)?);
    let reached = |c: &std::collections::BTreeMap<String, u64>| {
        !until.is_empty() && until.iter().all(|(t, n)| c.get(t).is_some_and(|&k| k >= *n))
    };
    while Instant::now() < end && !reached(&counts) {
        if let Some(Got::Data { topic, .. }) = v.next_message()? {
            *counts.entry(topic).or_default() += 1;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    for c in &v.channels {
        out!(
            "{:<36} {:<32} {:>7} messages ({:.0}/s)",
            c.topic,
            c.schema_name,
            counts[&c.topic],
            counts[&c.topic] as f64 / seconds
        );
    }
    let mut services: Vec<_> = v.services.keys().cloned().collect();
    services.sort();
    out!("services: {}", services.join(", "));
    v.close()?;
    if counts.values().all(|&n| n == 0) {
        bail!("--check {addr}: no message arrived in {seconds} s (is the rig running?)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{exposure_warning, verdict, ViewArgs};
    use crate::transport::service::{Orbit, ServiceReport};

    fn report(valid: bool, contact: Option<f64>) -> ServiceReport {
        ServiceReport {
            mode: "paced".into(),
            command_delay_ticks: 3,
            valid,
            invalid_reason: (!valid).then(|| "5 late commands in a row (limit 5)".into()),
            realtime_factor: 0.8,
            commands_due: 9998,
            first_contact_s: contact,
            levitated_max_orbit_um: Orbit { top: 9.5, bottom: 9.7 },
            ..Default::default()
        }
    }

    #[test]
    fn the_verdict_shows_the_drop_only_when_the_failure_caused_it() {
        let v = verdict(&report(true, Some(0.3118)), 0.3);
        assert!(v.failure.is_none());
        assert!(
            v.line.contains("levitated until the failure at 0.3 s (max orbit 9.5 µm top, 9.7 µm bottom)"),
            "{}",
            v.line
        );
        assert!(
            v.line.contains("first contact 11.8 ms after it") && v.line.contains("mode paced (d = 3)"),
            "{}",
            v.line
        );
        // Touchdown before the failure, an invalid run, or no touchdown at all: never shown.
        let early = verdict(&report(true, Some(0.12)), 0.3);
        assert!(early.failure.as_deref().is_some_and(|w| w.contains("at 0.1200 s, before the failure")));
        let invalid = verdict(&report(false, Some(0.3118)), 0.3);
        assert!(invalid.failure.as_deref().is_some_and(|w| w.contains("invalid (5 late commands in a row")));
        assert!(invalid.line.starts_with("verdict: NOT SHOWN"));
        let none = verdict(&report(true, None), 0.3);
        assert!(none.failure.as_deref().is_some_and(|w| w.contains("never touched")));
    }

    fn view(addr: &str, inject: bool, remote: bool) -> ViewArgs {
        ViewArgs {
            foxglove: Some(addr.into()),
            allow_inject: inject,
            allow_remote_inject: remote,
            display_hz: 200.0,
            trail: 100,
        }
    }

    #[test]
    fn the_view_listens_on_loopback_unless_told_and_injects_remotely_only_with_a_second_flag() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            view: ViewArgs,
        }
        // A bare --foxglove is loopback.
        let bare = Cli::try_parse_from(["x", "--foxglove"]).unwrap().view.options("r").unwrap().unwrap();
        assert_eq!((bare.host.as_str(), bare.port), ("127.0.0.1", 8765));
        // --allow-remote-inject means nothing without --allow-inject: named, not ignored.
        let e = Cli::try_parse_from(["x", "--foxglove", "--allow-remote-inject"]).err().unwrap().to_string();
        assert!(e.contains("--allow-inject"), "{e}");

        for addr in ["127.0.0.1:8765", "127.0.0.2:0", "[::1]:8765", "localhost:8765", "LOCALHOST:1"] {
            let o = view(addr, true, false).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(o.allow_inject && !o.remote_inject() && exposure_warning(&o).is_none(), "{addr}");
        }
        for addr in ["0.0.0.0:8765", "[::]:8765", "192.168.1.20:8765", "lab-host:8765", "[fe80::1]:9"] {
            let e = view(addr, true, false).options("r").expect_err(addr).to_string();
            assert!(e.contains("--allow-inject") && e.contains("--allow-remote-inject"), "{addr}: {e}");
            assert!(e.contains("not a loopback address"), "{addr}: {e}");
            let o = view(addr, true, true).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(o.remote_inject(), "{addr}");
            // Accepted, it says at start what that exposes.
            let w = exposure_warning(&o).unwrap_or_else(|| panic!("{addr}: no warning"));
            for what in ["no authentication", "cut the magnets' power", "reset the rig", &o.host] {
                assert!(w.contains(what), "{addr}: the warning does not say `{what}`: {w}");
            }
            // Without injection a remote view is only a view.
            let o = view(addr, false, false).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(!o.allow_inject && !o.remote_inject(), "{addr}");
        }
    }
}
