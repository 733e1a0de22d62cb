//! `rig-status`: a live view of a rig's status stream — achieved rate, overruns (the rig's / all),
//! execution time and round-trip percentiles, missed and rejected messages, active faults.
//!
//! `rig-status --connect tcp/127.0.0.1:7447 --rig-id rig-1`

use clap::Parser;
use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::app::status::status_job;

#[derive(Parser)]
#[command(name = "rig-status", about = "Live status of a rig on zenoh")]
struct Args {
    #[arg(long, default_value = "rig-1")]
    rig_id: String,
    /// Stop after this many status messages (runs until killed without it).
    #[arg(long)]
    count: Option<u64>,
    /// Give up when no status arrives for this long [s].
    #[arg(long, default_value_t = 10.0)]
    timeout: f64,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    flywheel_hil::app::exit(status_job(&a.zenoh, &a.rig_id, a.count, a.timeout))
}
