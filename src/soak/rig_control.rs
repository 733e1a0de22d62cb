//! What a campaign asks of a rig: to find it, to check its description, to lease it to the
//! campaign, and its control requests.

use std::time::{Duration, Instant};

use zenoh::Wait;

use super::{fleet, Result, SoakError};
use crate::transport::codec::Wire;
use crate::transport::keys::RigKeys;
use crate::transport::{node, pb};

/// How a campaign claims its rigs: a lease under its id, renewed while it runs and released at
/// its end, refusing other campaigns' requests on the rig meanwhile; one whose campaign died
/// expires after `duration` on the rig's clock.
#[derive(Debug, Clone)]
pub struct LeaseOptions {
    /// Tells this campaign from every other (random, 64 bits in hex by default).
    pub campaign_id: String,
    /// Who holds the rigs, for people: said in other campaigns' refusals and in the rig's status.
    pub holder: String,
    pub duration: Duration,
}

impl LeaseOptions {
    /// A lease for `holder` under a fresh random campaign id, for 30 s at a time.
    pub fn new(holder: &str) -> LeaseOptions {
        LeaseOptions {
            campaign_id: format!("{:016x}", rand::random::<u64>()),
            holder: holder.to_string(),
            duration: Duration::from_secs(30),
        }
    }

    /// How often the lease is renewed: six times per duration, so that a few renewals lost on
    /// the way do not lose the rig.
    pub(super) fn renew_every(&self) -> Duration {
        (self.duration / 6).max(Duration::from_millis(100))
    }
}

impl Default for LeaseOptions {
    /// `soak on <host> (pid <pid>)`.
    fn default() -> LeaseOptions {
        LeaseOptions::new(&default_holder())
    }
}

/// `soak on <host> (pid <pid>)`: who a campaign of this process is, for people.
pub fn default_holder() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unnamed host".into());
    format!("soak on {host} (pid {})", std::process::id())
}

/// The ids of every rig whose liveliness token is seen under the prefix, sorted; waits up to
/// `wait` for the first.
pub(super) fn discover(s: &zenoh::Session, wait: Duration) -> Result<Vec<String>> {
    let start = Instant::now();
    loop {
        let ids = fleet::alive_rigs(s)?;
        if !ids.is_empty() {
            return Ok(ids);
        }
        if start.elapsed() >= wait {
            return Err(SoakError::NoRig { rig_id: "(any)".into(), waited_s: wait.as_secs_f64() });
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Checks that rig `id` describes itself as a rig the campaign can use: its id, the campaign's
/// tick rate and configuration (the runner's own, whose digest the journal holds), driven from
/// the controller id `reference` the runner serves.
pub(super) fn check_description(
    s: &zenoh::Session,
    keys: &RigKeys,
    id: &str,
    expected: &pb::RigDescription,
) -> Result<()> {
    let mismatch = |what: String| SoakError::Mismatch { rig_id: id.to_string(), what };
    let bytes = node::ask(s, &keys.describe(), None, Duration::from_secs(10))
        .map_err(|e| mismatch(format!("its description could not be had ({e})")))?;
    let d = pb::RigDescription::from_wire(&bytes).map_err(|e| mismatch(format!("its description: {e}")))?;
    if d.rig_id != id {
        return Err(mismatch(format!("it describes itself as `{}`", d.rig_id)));
    }
    if d.controller_id != "reference" {
        return Err(mismatch(format!(
            "it drives from controller `{}`, the campaign's is `reference`",
            d.controller_id
        )));
    }
    if d.tick_rate_hz.to_bits() != expected.tick_rate_hz.to_bits() {
        return Err(mismatch(format!(
            "it ticks at {} Hz, the campaign at {} Hz",
            d.tick_rate_hz, expected.tick_rate_hz
        )));
    }
    if d.config_toml != expected.config_toml {
        let first = d.config_toml.lines().zip(expected.config_toml.lines()).find(|(a, b)| a != b);
        let what = match first {
            Some((theirs, ours)) => format!("its configuration differs: `{theirs}`, the campaign's `{ours}`"),
            None => "its configuration differs in length from the campaign's".to_string(),
        };
        return Err(mismatch(what));
    }
    Ok(())
}

/// Waits until rig `rig_id`'s liveliness token is seen, up to `limit`.
pub(super) fn wait_for_rig(s: &zenoh::Session, keys: &RigKeys, rig_id: &str, limit: Duration) -> Result<()> {
    let start = Instant::now();
    while start.elapsed() < limit {
        let replies = s
            .liveliness()
            .get(keys.alive_rig())
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| SoakError::Zenoh { what: "looking for the rig", reason: e.to_string() })?;
        if replies.recv().is_ok_and(|r| r.result().is_ok()) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Err(SoakError::NoRig { rig_id: rig_id.to_string(), waited_s: limit.as_secs_f64() })
}

/// How long a control request waits for its answer.
pub(super) const CONTROL_TIMEOUT: Duration = Duration::from_secs(30);

/// Claims or renews `lease` on the rig of `keys`.
pub(super) fn claim(
    s: &zenoh::Session,
    keys: &RigKeys,
    lease: &LeaseOptions,
    timeout: Duration,
) -> Result<pb::ControlReply> {
    let l = pb::Lease { holder: lease.holder.clone(), duration_s: lease.duration.as_secs_f64() };
    control_for(s, keys, &lease.campaign_id, pb::rig_control::Action::Lease(l), timeout)
}

/// One rig-control request from campaign `campaign_id`; an error reply is an error.
pub(super) fn control(
    s: &zenoh::Session,
    keys: &RigKeys,
    campaign_id: &str,
    a: pb::rig_control::Action,
) -> Result<pb::ControlReply> {
    control_for(s, keys, campaign_id, a, CONTROL_TIMEOUT)
}

/// [`control`], waiting up to `timeout` for the answer.
pub(super) fn control_for(
    s: &zenoh::Session,
    keys: &RigKeys,
    campaign_id: &str,
    a: pb::rig_control::Action,
    timeout: Duration,
) -> Result<pb::ControlReply> {
    let r = s
        .get(keys.control())
        .payload(pb::RigControl { action: Some(a), campaign_id: campaign_id.to_string() }.to_wire())
        .timeout(timeout)
        .wait()
        .map_err(|e| SoakError::Zenoh { what: "a control query", reason: e.to_string() })?;
    let reply = r.recv().map_err(|_| SoakError::NoAnswer)?;
    let bytes = reply.result().map_err(|_| SoakError::ErrorReply)?.payload().to_bytes();
    let m = pb::ControlReply::from_wire(bytes.as_ref())?;
    if !m.error.is_empty() {
        return Err(SoakError::Refused(m.error));
    }
    Ok(m)
}
