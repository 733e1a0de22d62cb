//! `flywheel-hil fleet`: a local fleet for soak campaigns — a zenoh router in this process and N
//! rig services (`serve --client`), each in a process of its own, until stopped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use super::RigSource;
use crate::transport::keys;

/// What `fleet` is asked to start.
pub struct FleetArgs<'a> {
    pub rigs: usize,
    /// The router's endpoint, e.g. tcp/127.0.0.1:7447.
    pub listen: &'a str,
    /// Rig ids are `<prefix>-1` … `<prefix>-N`.
    pub prefix: &'a str,
    /// Each rig's log (stdout and stderr) goes to `<logs>/<id>.log`.
    pub logs: &'a Path,
    /// Stop after this long [s]; run until killed without it.
    pub duration_s: Option<f64>,
}

/// The rig ids a fleet of `n` with `prefix` serves.
pub fn rig_ids(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("{prefix}-{i}")).collect()
}

/// Opens a zenoh router listening on `listen` (multicast scouting off).
pub fn router(listen: &str) -> Result<zenoh::Session> {
    let mut c = crate::transport::node::loopback_config(&[listen.to_string()], &[])?;
    c.insert_json5("mode", "\"router\"").map_err(|e| anyhow::anyhow!("router config: {e}"))?;
    Ok(crate::transport::node::open(c)?)
}

/// A rig process: `serve` as a client of the router, lockstep, controller `reference`, waiting
/// for work however long no campaign comes (`--wait-for-work`). It is sent SIGTERM when this
/// process dies, however it dies.
fn spawn_rig(src: &RigSource, listen: &str, id: &str, log: &Path) -> Result<Child> {
    let exe = std::env::current_exe().context("finding this program to start the rigs")?;
    let out = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
    let mut cmd = Command::new(exe);
    cmd.args(["serve", "--client", "--connect", listen, "--rig-id", id, "--mode", "lockstep"]).args([
        "--command-timeout",
        "5",
        "--wait-for-work",
    ]);
    if let Some(c) = &src.config {
        cmd.arg("--config").arg(c);
    }
    for s in &src.set {
        cmd.arg("--set").arg(s);
    }
    cmd.stdin(Stdio::null()).stdout(out.try_clone()?).stderr(out);
    use std::os::unix::process::CommandExt as _;
    // SAFETY: prctl with PR_SET_PDEATHSIG only sets a flag of the child; it is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn().with_context(|| format!("starting rig `{id}`"))
}

/// Starts the router and the rigs (none: the router alone, for rigs on other hosts), says where
/// they are, and watches them: a rig that exits is said (not restarted: a campaign drops it and
/// runs its episode on another). Returns when every rig has exited or `duration_s` has passed
/// (the rigs are then stopped).
pub fn fleet_job(src: &RigSource, a: FleetArgs<'_>) -> Result<()> {
    keys::check_id(a.prefix).map_err(|e| anyhow::anyhow!("--prefix: {e}"))?;
    if let Some(d) = a.duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: expected a positive number of seconds");
        }
    }
    // The rigs load the config themselves; a bad one is said here, once, instead of N times.
    config_check(src)?;
    std::fs::create_dir_all(a.logs).with_context(|| format!("creating {}", a.logs.display()))?;
    let _router = router(a.listen).with_context(|| format!("the router on {}", a.listen))?;
    let ids = rig_ids(a.prefix, a.rigs);
    let mut rigs: Vec<(String, PathBuf, Option<Child>)> = Vec::with_capacity(ids.len());
    for id in &ids {
        let log = a.logs.join(format!("{id}.log"));
        let child = spawn_rig(src, a.listen, id, &log)?;
        rigs.push((id.clone(), log, Some(child)));
    }
    match (ids.first(), ids.last()) {
        (Some(first), Some(last)) => out!(
            "fleet: router on {}, {} rigs ({first} … {last}), each `serve --client --mode lockstep`; logs in {}",
            a.listen,
            ids.len(),
            a.logs.display()
        ),
        _ => out!("fleet: router on {}, no rigs of its own (rigs elsewhere connect to it)", a.listen),
    }
    out!("run a campaign on them with: flywheel-hil soak --fleet --client --connect {}", a.listen);
    let start = Instant::now();
    loop {
        for (id, log, child) in rigs.iter_mut() {
            let Some(c) = child else { continue };
            if let Ok(Some(status)) = c.try_wait() {
                eprintln!("fleet: rig `{id}` exited ({status}); its log: {}", log.display());
                *child = None;
            }
        }
        if !rigs.is_empty() && rigs.iter().all(|(_, _, c)| c.is_none()) {
            bail!("every rig of the fleet has exited");
        }
        if a.duration_s.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    for (_, _, child) in rigs.iter_mut() {
        if let Some(c) = child {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
    out!("fleet: stopped after {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

fn config_check(src: &RigSource) -> Result<()> {
    crate::config::load_rig(src.config.as_deref(), &src.set)?;
    Ok(())
}
