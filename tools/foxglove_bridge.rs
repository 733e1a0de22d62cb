//! `foxglove-bridge`: serves a rig on zenoh to Foxglove over its WebSocket protocol.
//!
//! `foxglove-bridge --connect tcp/127.0.0.1:7447 --rig-id rig-1 [--foxglove 127.0.0.1:8765]
//! [--display-hz 200] [--allow-inject]`, then in Foxglove: Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:8765`, and import the layout `tools/foxglove/flywheel-hil.json`. The bridge
//! listens on loopback unless told otherwise; `--allow-inject` on any other address is refused
//! unless `--allow-remote-inject` accepts that anyone who reaches the port may change the rig.
//!
//! `foxglove-bridge --check 127.0.0.1:8765` connects to a bridge as a viewer and prints what
//! arrives per topic.

use clap::Parser;
use flywheel_hil::app::foxglove::{bridge_job, check_job, ViewArgs};
use flywheel_hil::app::net::ZenohArgs;

#[derive(Parser)]
#[command(name = "foxglove-bridge", about = "Serve a rig on zenoh to Foxglove (WebSocket)")]
struct Args {
    #[arg(long, default_value = "rig-1")]
    rig_id: String,
    /// Stop after this many seconds of wall time (runs until killed without it).
    #[arg(long)]
    duration: Option<f64>,
    /// Print the bridge's counters this often [s].
    #[arg(long, default_value_t = 5.0)]
    report_every: f64,
    /// Instead of bridging: connect to the bridge at ADDR as a viewer, subscribe to everything
    /// and print what arrives per topic.
    #[arg(long, value_name = "ADDR")]
    check: Option<String>,
    /// How long --check listens [s] (at most, with --check-until).
    #[arg(long, default_value_t = 3.0)]
    check_seconds: f64,
    /// With --check: stop listening once TOPIC has N messages (repeatable; all must be reached).
    #[arg(long, value_name = "TOPIC=N")]
    check_until: Vec<String>,
    #[command(flatten)]
    view: ViewArgs,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    flywheel_hil::app::exit(match &a.check {
        Some(addr) => check_job(addr, a.check_seconds, &a.check_until),
        None => bridge_job(&a.zenoh, &a.rig_id, &a.view, a.duration, a.report_every),
    })
}
