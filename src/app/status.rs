//! The status view's body.

use std::time::Duration;

use anyhow::Result;
use zenoh::Wait;

use super::net::ZenohArgs;
use super::positive;
use crate::transport::codec::Wire;
use crate::transport::{keys::RigKeys, pb};

/// The status view's body: one line per status message of `rig_id`, `count` of them (or forever).
pub fn status_job(z: &ZenohArgs, rig_id: &str, count: Option<u64>, timeout_s: f64) -> Result<()> {
    let keys = RigKeys::new(rig_id)?;
    let session = z.open()?;
    let sub = session.declare_subscriber(keys.status()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let timeout = Duration::from_secs_f64(positive("--timeout", timeout_s)?);
    let mut seen = 0u64;
    out!(
        "{:>9} {:>9} {:>5} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7}  faults",
        "tick",
        "sim [s]",
        "RTF",
        "rate Hz",
        "overruns",
        "TETp50",
        "TETp99",
        "RTTp50",
        "RTTp99",
        "late",
        "reject"
    );
    while count.is_none_or(|n| seen < n) {
        let s = sub
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .ok_or_else(|| anyhow::anyhow!("no status from rig {rig_id} within {timeout_s} s"))?;
        let Ok(m) = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()) else {
            continue;
        };
        let h = m.header.unwrap_or_default();
        out!(
            "{:>9} {:>9.3} {:>5.2} {:>8.0} {:>9} {:>8.1} {:>8.1} {:>8.0} {:>8.0} {:>7} {:>7}  {:?}{}{}{}{}",
            h.tick,
            h.sim_time_s,
            m.realtime_factor,
            m.achieved_rate_hz,
            format!("{}/{}", m.overruns_rig, m.overruns),
            m.tet_p50_us,
            m.tet_p99_us,
            m.round_trip_p50_us,
            m.round_trip_p99_us,
            m.late_commands,
            m.rejected_messages,
            m.active_fault_ids,
            if m.watchdog_fired { " WATCHDOG" } else { "" },
            if m.paused { " PAUSED" } else { "" },
            if m.armed { "" } else { " NOT ARMED" },
            if m.valid { String::new() } else { format!(" INVALID: {}", m.invalid_reason) },
        );
        seen += 1;
    }
    Ok(())
}
