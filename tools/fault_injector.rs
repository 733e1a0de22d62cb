//! `fault-injector`: inject, clear and list the rig's faults over zenoh, in the style of PX4's
//! `failure` command, printing the rig's acknowledgement and fault table.
//!
//! ```text
//! fault-injector --connect tcp/127.0.0.1:7447 inject mb:all:power_loss --at 0.3
//! fault-injector --connect tcp/127.0.0.1:7447 inject sensor:probe.top_x:offset=0.5
//! fault-injector --connect tcp/127.0.0.1:7447 list
//! fault-injector --connect tcp/127.0.0.1:7447 clear 2
//! ```

use clap::Parser;
use flywheel_hil::app::faults::{fault_job, FaultAction};
use flywheel_hil::app::net::ZenohArgs;

#[derive(Parser)]
#[command(name = "fault-injector", about = "Inject, clear and list the rig's faults over zenoh")]
struct Args {
    #[arg(long, default_value = "rig-1")]
    rig_id: String,
    /// How long to wait for the rig's acknowledgement [s].
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(subcommand)]
    action: FaultAction,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    flywheel_hil::app::exit(fault_job(&a.zenoh, &a.rig_id, &a.action, a.timeout).map(|_| ()))
}
