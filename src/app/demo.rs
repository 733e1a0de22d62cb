//! `flywheel-hil demo`: the rig and the reference controller as separate zenoh participants,
//! recorded through a drop, and what the run showed.

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Duration;

use anyhow::{bail, Context, Result};

use super::foxglove::ViewArgs;
use super::net::ZenohArgs;
use super::rig::write_drop_outputs;
use super::serve::{options, RtArgs};
use super::verdict::verdict;
use super::{positive, RigSource};
use crate::config;
use crate::rig::LoopMode;
use crate::transport::service;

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
    /// The fast path over the UDP link instead of zenoh.
    pub udp: bool,
    /// UDP: the controller polls its socket.
    pub controller_poll: bool,
}

/// `flywheel-hil demo`: the rig (paced or real time) and the reference controller as separate
/// zenoh participants (the controller in its own process), recorded; the magnetic bearings fail
/// at `fail_at_s`; the run goes on through the drop; then the recording, the PIs, the rig's
/// statistics and the drop plots are written to `out`, and one line says what the run showed.
/// Fails (after writing everything) when the run was invalid, the rotor touched down before the
/// failure, or never after it.
pub fn demo_job(src: &RigSource, z: &ZenohArgs, d: DemoArgs<'_>, rt: &RtArgs, view: &ViewArgs) -> Result<()> {
    let DemoArgs { mode, speed, duration_s, fail_at_s, out, udp, controller_poll } = d;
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
    if udp {
        let (bind, controller) = cfg.udp.addresses().map_err(anyhow::Error::msg)?;
        let u = service::UdpLinkOptions { bind, controller, allow_remote: false };
        u.check().map_err(anyhow::Error::msg)?;
        o.udp = Some(u);
    }
    // The controller runs in its own process; the rig arms once it has answered sample 0.
    let exe = std::env::current_exe().context("locating this executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["controller", "--rig-id", rig_id, "--controller-id", &o.controller_id]);
    if udp {
        cmd.args(["--link", "udp"]);
    }
    if controller_poll {
        cmd.arg("--poll");
    }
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
    crate::output::write_json(&out.join("events.json"), &output.events)?;
    if let Some(e) = &output.physics_error {
        bail!("the rig stopped: {e} (rig.json and events.json are in {})", out.display());
    }
    write_drop_outputs(rig, &output.truth, out, output.report.wall_time_s, "demo drop")?;
    let r = &output.report;
    out!(
        "demo: {} ticks at {:.0} Hz in {:.2} s wall; TET p50 {:.1} µs p99 {:.1} µs; command round trip p50 {:.0} µs p99 {:.0} µs\n\
         recording: {} ({} messages)\nindices: {}\nrig statistics: {}\nplots: {}",
        r.run.status.ticks,
        r.tick_rate_hz,
        r.wall_time_s,
        r.run.tet_wall.p50_us,
        r.run.tet_wall.p99_us,
        r.run.round_trip.p50_us,
        r.run.round_trip.p99_us,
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
