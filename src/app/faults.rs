//! The fault injector's and rig control's requests to a rig.

use std::time::Duration;

use anyhow::{bail, Context, Result};

use super::net::ZenohArgs;
use super::positive;
use crate::rig::faults::parse_fault;
use crate::transport::codec::Wire;
use crate::transport::{keys::RigKeys, node, pb};

/// What the fault injector is asked to do.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum FaultAction {
    /// Inject a fault, now or at a simulated time: e.g. `inject mb:all:power_loss --at 0.3`,
    /// `inject side_load:top:x:444.82`, `inject sensor:probe.top_x:offset=0.5`,
    /// `inject excite:top_x:250:5e-6` (a sensitivity test's sine).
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
    let req = pb::RigControl { action: Some(action), ..Default::default() };
    let timeout = Duration::from_secs_f64(positive("--timeout", timeout_s)?);
    let bytes = node::ask(&session, &keys.control(), Some(req.to_wire()), timeout)?;
    let reply =
        pb::ControlReply::from_wire(bytes.as_slice()).context("the rig's reply is not a ControlReply")?;
    if !reply.error.is_empty() {
        bail!("the rig refused: {}", reply.error);
    }
    Ok(reply)
}
