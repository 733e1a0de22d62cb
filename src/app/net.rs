//! What the network jobs share: how a participant joins zenoh ([`ZenohArgs`]), what it says when
//! the rig comes and goes, and how long it runs.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};

use super::positive;
use crate::transport::node;

/// How a participant joins zenoh.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ZenohArgs {
    /// A zenoh JSON5 configuration file (client of a router, TLS, access control, …). Without it:
    /// a peer on loopback with multicast scouting off.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// zenoh endpoints to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Join as a zenoh client of what --connect (or the config file) names. A peer routes for
    /// its clients but not between other peers: an observer (bridge, recorder, status) that is a
    /// client of the rig sees every participant's messages, the controller's commands included.
    #[arg(long)]
    pub client: bool,
}

impl ZenohArgs {
    /// For a job that runs the rig and other participants itself: the rig's arguments (with no
    /// endpoint given, it listens on a free loopback port) and the others' (they connect to the
    /// rig). A zenoh config file or explicit endpoints are used as given.
    pub fn hub_and_peer(&self) -> Result<(ZenohArgs, ZenohArgs)> {
        let mut rig = self.clone();
        if self.zenoh_config.is_none() && self.listen.is_empty() && self.connect.is_empty() {
            let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
            rig.listen = vec![format!("tcp/127.0.0.1:{port}")];
        }
        let mut peer = self.clone();
        if self.zenoh_config.is_none() && self.connect.is_empty() {
            (peer.listen, peer.connect) = (Vec::new(), rig.listen.clone());
        }
        Ok((rig, peer))
    }

    /// Opens the session these arguments describe; `--listen`/`--connect` add to a file's
    /// endpoints.
    pub fn open(&self) -> Result<zenoh::Session> {
        let mut c = match &self.zenoh_config {
            Some(p) => zenoh::Config::from_file(p)
                .map_err(|e| anyhow::anyhow!("--zenoh-config {}: {e}", p.display()))?,
            None if !self.client => {
                return Ok(node::open(node::loopback_config(&self.listen, &self.connect)?)?)
            }
            None if self.connect.is_empty() => {
                bail!("--client needs --connect (or a --zenoh-config naming where to connect)")
            }
            None => node::loopback_config(&[], &[])?,
        };
        if self.client {
            c.insert_json5("mode", "\"client\"").map_err(|e| anyhow::anyhow!("--client: {e}"))?;
            // An observer may start before the rig: it keeps trying to connect for 30 s.
            c.insert_json5("connect/timeout_ms", "30000").map_err(|e| anyhow::anyhow!("--client: {e}"))?;
        }
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.listen.is_empty() {
            c.insert_json5("listen/endpoints", &json(&self.listen))
                .map_err(|e| anyhow::anyhow!("--listen: {e}"))?;
        }
        if !self.connect.is_empty() {
            c.insert_json5("connect/endpoints", &json(&self.connect))
                .map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
        }
        Ok(node::open(c)?)
    }
}

/// What `who` says on stderr when rig `rig`'s liveliness token goes, and when it is back: a
/// participant that notices the rig crashed (or the network lost it) says so at once.
pub(super) fn rig_presence_line(who: String, rig: String) -> impl Fn(bool) + Send + Sync + 'static {
    let seen = std::sync::atomic::AtomicBool::new(false);
    let gone_at = std::sync::Mutex::new(None::<Instant>);
    move |up| {
        let mut g = gone_at.lock().unwrap_or_else(|e| e.into_inner());
        if !up {
            *g = Some(Instant::now());
            eprintln!("{who}: rig `{rig}` is gone (stopped, crashed or out of reach: its liveliness token was withdrawn)");
        } else if let Some(t) = g.take() {
            eprintln!("{who}: rig `{rig}` is back after {:.1} s", t.elapsed().as_secs_f64());
        } else if !seen.swap(true, std::sync::atomic::Ordering::Relaxed) {
            tracing::info!("{who}: rig `{rig}` is up");
        }
    }
}

/// Waits `duration_s` of wall time (`--duration`, checked), or forever without it.
pub(super) fn run_for(duration_s: Option<f64>) -> Result<()> {
    match duration_s {
        Some(d) => std::thread::sleep(Duration::from_secs_f64(positive("--duration", d)?)),
        None => loop {
            std::thread::sleep(Duration::from_secs(3600));
        },
    }
    Ok(())
}
