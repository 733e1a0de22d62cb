//! The reference controller as a zenoh participant (or over the UDP fast link), and a controller that dies on cue.

use std::path::PathBuf;

use anyhow::Result;

use super::net::{rig_presence_line, run_for, ZenohArgs};
use crate::config;
use crate::rig::controller::{Command, Controller, Observation, ReferenceController};
use crate::transport::{node, udp_node};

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
    /// The fast path's link: `zenoh`, or `udp` (samples on `[rig.udp]`'s controller address,
    /// commands to its rig address).
    #[arg(long, value_parser = ["zenoh", "udp"], default_value = "zenoh")]
    pub link: String,
    /// UDP: wait for a sample by polling the socket (a core spent, less latency) instead of in
    /// the OS.
    #[arg(long)]
    pub poll: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl ControllerArgs {
    /// Answers every fast sample of the rig until the duration ends.
    pub fn run(&self) -> Result<()> {
        let (_, cfg) = config::load_rig(self.config.as_deref(), &self.set)?;
        let ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        if self.link == "udp" {
            if self.exit_after_tick.is_some() {
                anyhow::bail!("--exit-after-tick: only on the zenoh link");
            }
            let (rig, local) = cfg.udp.addresses().map_err(anyhow::Error::msg)?;
            let wait = if self.poll { udp_node::Wait::Poll } else { udp_node::Wait::Block };
            let _guard =
                udp_node::serve_udp_controller(local, rig, &self.rig_id, &self.controller_id, ctl, wait)
                    .map_err(|e| anyhow::anyhow!("the UDP link on {local}: {e}"))?;
            return run_for(self.duration);
        }
        let session = self.zenoh.open()?;
        let (rig, id) = (&self.rig_id, &self.controller_id);
        let on_rig = rig_presence_line(format!("controller `{id}`"), rig.clone());
        let _guard = match self.exit_after_tick {
            Some(last) => {
                node::serve_controller_watching(&session, rig, id, DiesAfter { inner: ctl, last }, on_rig)?
            }
            None => node::serve_controller_watching(&session, rig, id, ctl, on_rig)?,
        };
        run_for(self.duration)
    }
}

/// A controller that exits the process on the first tick after `last`: a controller that dies
/// at a known point of the run, for tests of the rig's watchdog.
struct DiesAfter<C> {
    inner: C,
    last: u64,
}

impl<C: Controller> Controller for DiesAfter<C> {
    fn step(&mut self, obs: &Observation) -> Command {
        if obs.tick > self.last {
            eprintln!("controller: exiting at tick {} (--exit-after-tick {})", obs.tick, self.last);
            std::process::exit(0);
        }
        self.inner.step(obs)
    }
}
