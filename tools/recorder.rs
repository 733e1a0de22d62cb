//! `recorder`: writes every stream of a rig to MCAP with the protobuf schemas embedded (opens in
//! Foxglove and PlotJuggler); `recorder --to-csv FILE.mcap DIR` converts a recording to CSV.
//!
//! `recorder --connect tcp/127.0.0.1:7447 --rig-id rig-1 --out run.mcap --duration 10`
//! `recorder --connect tcp/127.0.0.1:7447 --rig-id rig-1 --out soak.mcap --split-mb 500` (a soak
//! of hours: `soak-0000.mcap`, `soak-0001.mcap`, …, each openable alone)
//! `recorder --check soak-*.mcap` (each part complete, or truncated with what was recovered)

use std::path::PathBuf;

use clap::Parser;
use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::app::recorder::record_job;
use flywheel_hil::record::Split;

#[derive(Parser)]
#[command(name = "recorder", about = "Record a rig's streams to MCAP, or convert a recording to CSV")]
struct Args {
    #[arg(long, default_value = "rig-1")]
    rig_id: String,
    /// The MCAP file to write.
    #[arg(long, default_value = "recording.mcap")]
    out: PathBuf,
    /// Wall-clock seconds to record (until killed without it).
    #[arg(long)]
    duration: Option<f64>,
    /// Start a new file (`<stem>-0001.mcap`, …) once one holds this many MB.
    #[arg(long)]
    split_mb: Option<f64>,
    /// Start a new file once one spans this many seconds of wall time.
    #[arg(long)]
    split_seconds: Option<f64>,
    /// Read recorded files through instead of recording: each is reported complete, or
    /// truncated (cut short by a kill) with the messages recovered before the cut. Fails when
    /// one is not MCAP.
    #[arg(long, num_args = 1.., value_name = "FILE", conflicts_with = "to_csv")]
    check: Option<Vec<PathBuf>>,
    /// Convert MCAP FILE to one CSV per topic in DIR instead of recording.
    #[arg(long, num_args = 2, value_names = ["FILE", "DIR"])]
    to_csv: Option<Vec<PathBuf>>,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn split(a: &Args) -> anyhow::Result<Split> {
    for (name, v) in [("--split-mb", a.split_mb), ("--split-seconds", a.split_seconds)] {
        if let Some(v) = v {
            anyhow::ensure!(v.is_finite() && v > 0.0, "{name} {v}: must be a positive number");
        }
    }
    Ok(Split { max_bytes: a.split_mb.map(|m| (m * 1e6) as u64), max_seconds: a.split_seconds })
}

fn check(files: &[PathBuf]) -> anyhow::Result<()> {
    for f in files {
        let c = flywheel_hil::record::check_part(f)?;
        match &c.truncated {
            None => println!("{}: complete, {} messages, {} bytes", f.display(), c.messages, c.bytes),
            Some(why) => println!(
                "{}: truncated ({why}); {} messages recovered from {} bytes (`recorder --to-csv` converts them)",
                f.display(),
                c.messages,
                c.bytes
            ),
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    if let Some(files) = &a.check {
        return flywheel_hil::app::exit(check(files));
    }
    let r = match &a.to_csv {
        Some(v) => flywheel_hil::record::mcap_to_csv(&v[0], &v[1])
            .map(|files| {
                for (p, n) in files {
                    println!("{}: {n} rows", p.display());
                }
            })
            .map_err(anyhow::Error::from),
        None => split(&a).and_then(|s| record_job(&a.zenoh, &a.rig_id, &a.out, a.duration, s)),
    };
    flywheel_hil::app::exit(r)
}
