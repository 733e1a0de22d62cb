//! `reference-detector`: the reference fault detector as a zenoh participant. It reads only the
//! rig's fast samples (probes and coil currents, as a real monitor would), publishes its alarms
//! and heartbeats on the rig's `alarm` key, and runs until killed (or `--duration`). With
//! `--exit-after-samples N` it exits after N samples: a detector that drops out, for tests.
//!
//! `reference-detector --rig-id soak --connect tcp/127.0.0.1:7447`; `--rig-id fleet-1,fleet-2`
//! serves several rigs (a detector of its own state for each; every alarm names its rig).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Result;
use clap::Parser;
use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::config;
use flywheel_hil::rig::controller::Observation;
use flywheel_hil::soak::detector::{serve_detector, Detector, Raised, ReferenceDetector, ReferenceParams};

#[derive(Parser)]
#[command(name = "reference-detector", about = "The reference fault detector over zenoh")]
struct Args {
    /// The rig or rigs (comma separated) to watch.
    #[arg(long, default_value = "rig-1", value_delimiter = ',')]
    rig_id: Vec<String>,
    #[arg(long, default_value = "reference")]
    detector_id: String,
    /// Stop after this many seconds of wall time.
    #[arg(long)]
    duration: Option<f64>,
    /// Exit after this many samples (a detector that drops out).
    #[arg(long)]
    exit_after_samples: Option<u64>,
    /// Rig config the thresholds come from (the bundled one when absent).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// Counts samples and exits the process after the limit.
struct Limited {
    inner: ReferenceDetector,
    seen: Arc<AtomicU64>,
    limit: Option<u64>,
}

impl Detector for Limited {
    fn observe(&mut self, obs: &Observation, out: &mut Vec<Raised>) {
        let n = self.seen.fetch_add(1, Ordering::Relaxed) + 1;
        if self.limit.is_some_and(|l| n > l) {
            eprintln!("reference-detector: exiting after {} samples", n - 1);
            std::process::exit(0);
        }
        self.inner.observe(obs, out);
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

fn run() -> Result<()> {
    let a = Args::parse();
    let (p, cfg) = config::load_rig(a.config.as_deref(), &a.set)?;
    let session = a.zenoh.open()?;
    // The sample limit counts every rig's samples.
    let seen = Arc::new(AtomicU64::new(0));
    let mut guards = Vec::with_capacity(a.rig_id.len());
    for rig in &a.rig_id {
        let det = Limited {
            inner: ReferenceDetector::new(ReferenceParams::from_config(&p, &cfg)),
            seen: seen.clone(),
            limit: a.exit_after_samples,
        };
        guards.push(serve_detector(&session, rig, &a.detector_id, det)?);
    }
    match a.duration {
        Some(d) if d.is_finite() && d > 0.0 => std::thread::sleep(Duration::from_secs_f64(d)),
        Some(d) => anyhow::bail!("--duration {d}: must be a positive number of seconds"),
        None => loop {
            std::thread::sleep(Duration::from_secs(3600));
        },
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    flywheel_hil::app::exit(run())
}
