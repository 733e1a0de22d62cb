//! The command-line jobs. This is the only layer that reads the wall clock, shows progress and
//! writes files.
//!
//! One file per job: [`drop`] (`drop` and `sweep`), [`bearing`], [`sfd`], [`rig`], [`whirl_map`],
//! [`serve`], [`demo`], [`controller`], [`fleet`], [`soak`], and the tools' bodies: [`faults`]
//! (the fault injector), [`recorder`], [`status`] and [`foxglove`] (the bridge and its check).
//! [`net`] is what the network jobs share; this module what every job shares.

/// Prints to standard output; a closed pipe (`flywheel-hil … | head`) ends the output quietly
/// instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

use std::path::PathBuf;

use anyhow::{bail, Result};

pub mod bearing;
pub mod controller;
pub mod demo;
pub mod drop;
pub mod faults;
pub mod fleet;
pub mod foxglove;
pub mod frame;
pub mod linearize;
pub mod net;
pub mod recorder;
pub mod rig;
pub mod sensitivity;
pub mod serve;
pub mod sfd;
pub mod soak;
pub mod status;
pub mod verdict;
pub mod whirl_map;

use crate::config;
use crate::rig_params::RigParams;

/// The exit of a command-line program: the whole error chain on one line, no backtrace (errors
/// at this level are about the user's input), and a failure status.
pub fn exit(result: Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Options shared by the jobs that load the rig.
#[derive(Debug, Clone, Default)]
pub struct RigSource {
    pub config: Option<PathBuf>,
    pub set: Vec<String>,
}

impl RigSource {
    pub fn load(&self) -> Result<RigParams> {
        Ok(config::load(self.config.as_deref(), &self.set)?)
    }
}

/// `v` when it is a positive number of seconds, else an error naming option `name`.
fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        bail!("{name} {v}: must be a positive number of seconds")
    }
}
