//! `flywheel-hil serve`: the rig on zenoh, and the service options it shares with `demo`.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};

use super::foxglove::ViewArgs;
use super::net::ZenohArgs;
use super::{positive, RigSource};
use crate::rig::faults::{admit_all, parse_fault};
use crate::rig::LoopMode;
pub use crate::transport::service::OnControllerLost;
use crate::transport::service::{self, RtOptions, ServiceOptions};
use crate::{config, output};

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
    /// Arm without limit (`--wait-for-work`).
    pub wait_for_work: bool,
    pub on_controller_lost: OnControllerLost,
    pub fail_at_s: Option<f64>,
    pub faults: &'a [String],
    pub state_out: Option<&'a Path>,
    /// Where `rig.json` and `events.json` go.
    pub out: Option<&'a Path>,
    pub rt: &'a RtArgs,
    pub view: &'a ViewArgs,
    /// The fast path over UDP (`[rig.udp]`) instead of zenoh.
    pub udp: bool,
    /// Let the UDP link use addresses off this host.
    pub udp_allow_remote: bool,
}

/// Builds the service options shared by `serve` and `demo`.
pub(super) fn options(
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
    // Refused here, before any network is opened, as the rig would refuse them.
    admit_all(o.faults.iter().map(|(f, _)| f), tick_rate_hz)?;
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
    if a.wait_for_work {
        o.arm_timeout = Duration::MAX;
    }
    o.controller_id = a.controller_id.to_string();
    o.on_controller_lost = a.on_controller_lost;
    o.speed = positive("--speed", a.speed)?;
    if a.udp {
        let (bind, controller) = cfg.udp.addresses().map_err(anyhow::Error::msg)?;
        let u = service::UdpLinkOptions { bind, controller, allow_remote: a.udp_allow_remote };
        u.check().map_err(anyhow::Error::msg)?;
        o.udp = Some(u);
    }
    let session = z.open()?;
    let handle = service::start(params, cfg, &session, o)?;
    let _view = a.view.start(&session, a.rig_id)?;
    let out = handle.join()?;
    if let Some(p) = a.state_out {
        let hex: String = out.rig.integrator.y.iter().map(|v| format!("{:016x}", v.to_bits())).collect();
        std::fs::write(p, hex + "\n").with_context(|| format!("writing {}", p.display()))?;
    }
    out!("{}", serde_json::to_string_pretty(&out.report)?);
    if let Some(dir) = a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        output::write_json(&dir.join("rig.json"), &out.report)?;
        output::write_json(&dir.join("events.json"), &out.events)?;
        out!("rig.json and events.json: {}", dir.display());
    }
    if let Some(t) = out.report.bearing_failed_at_s {
        // What the drop showed, as the demo says it; a rig says it and still ends as its run did.
        out!("{}", super::verdict::verdict(&out.report, (t * 1e6).round() / 1e6).line);
    }
    match out.physics_error {
        Some(e) => bail!("the rig stopped: {e}"),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_the_rig_would_refuse_is_refused_before_anything_starts() {
        let with = |spec: &str| {
            let faults = [spec.to_string()];
            options("r", LoopMode::Lockstep, 10_000.0, None, None, &faults, &RtArgs::default())
        };
        let e = with("excite:top_x:5000:1e-6").unwrap_err().to_string();
        assert!(e.contains("Nyquist frequency 5000 Hz"), "{e}");
        assert_eq!(with("excite:top_x:4999:1e-6").unwrap().faults.len(), 1);
    }
}
