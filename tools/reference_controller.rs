//! `reference-controller`: the reference AMB controller as a zenoh participant. It answers every
//! fast sample of the rig `--rig-id` with a command carrying that sample's tick, until
//! `--duration` seconds of wall time have passed (or forever without it). With
//! `--exit-after-tick N` it answers ticks up to N and then exits at once: a controller that dies
//! at a known point of the run, for tests of the rig's watchdog.
//!
//! `reference-controller --rig-id rig-1 --connect tcp/127.0.0.1:7447`

use clap::Parser;
use flywheel_hil::app::controller::ControllerArgs;

#[derive(Parser)]
#[command(name = "reference-controller", about = "The reference AMB controller over zenoh")]
struct Args {
    #[command(flatten)]
    args: ControllerArgs,
}

fn main() -> std::process::ExitCode {
    flywheel_hil::app::exit(Args::parse().args.run())
}
