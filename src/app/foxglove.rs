//! The live Foxglove view: its options for `demo` and `serve`, and the `foxglove-bridge` tool's
//! bodies (serving a rig, checking a bridge as a viewer).

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use super::net::ZenohArgs;
use super::positive;

/// The live Foxglove view, for `demo`, `serve` and the `foxglove-bridge` tool.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ViewArgs {
    /// Serve the rig to Foxglove over WebSocket on ADDR (127.0.0.1:8765 when given bare).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Let the Foxglove view inject faults and control the rig (refused without it).
    #[arg(long)]
    pub allow_inject: bool,
    /// With --allow-inject on an address other than loopback: accept that anyone who can reach
    /// the port may cut the magnets' power or reset the rig (the Foxglove WebSocket has no
    /// authentication). Refused without it.
    #[arg(long, requires = "allow_inject")]
    pub allow_remote_inject: bool,
    /// Rate of the fast display streams and orbit views [per simulated second].
    #[arg(long, default_value_t = 200.0)]
    pub display_hz: f64,
    /// Ground-truth samples of orbit trail in each orbit view.
    #[arg(long, default_value_t = 100)]
    pub trail: usize,
}

impl ViewArgs {
    /// The bridge's options for `rig_id`, when a view was asked for.
    pub fn options(&self, rig_id: &str) -> Result<Option<crate::view::bridge::BridgeOptions>> {
        let Some(addr) = &self.foxglove else { return Ok(None) };
        let (host, port) = parse_addr(addr)?;
        let o = crate::view::bridge::BridgeOptions {
            rig_id: rig_id.into(),
            host,
            port,
            display_rate_hz: self.display_hz,
            trail_samples: self.trail,
            allow_inject: self.allow_inject,
            allow_remote_inject: self.allow_remote_inject,
            ..Default::default()
        };
        o.check()?;
        Ok(Some(o))
    }

    /// Starts the bridge on `session` when a view was asked for, printing where to connect.
    pub fn start(
        &self,
        session: &zenoh::Session,
        rig_id: &str,
    ) -> Result<Option<crate::view::bridge::Bridge>> {
        let Some(o) = self.options(rig_id)? else { return Ok(None) };
        if let Some(w) = exposure_warning(&o) {
            eprintln!("{w}");
        }
        let b = crate::view::bridge::Bridge::start(session, o.clone())?;
        eprintln!(
            "foxglove: ws://{}:{} (Foxglove → Open connection → Foxglove WebSocket; layout tools/foxglove/flywheel-hil.json); fault injection {}",
            o.host,
            b.port(),
            if o.allow_inject { "allowed" } else { "refused (--allow-inject)" }
        );
        Ok(Some(b))
    }
}

/// What a bridge that lets anyone on the network change the rig says at start.
fn exposure_warning(o: &crate::view::bridge::BridgeOptions) -> Option<String> {
    o.remote_inject().then(|| {
        format!(
            "foxglove: WARNING: fault injection and rig control are open on {}:{}, which is not \
             loopback (--allow-remote-inject). The Foxglove WebSocket has no authentication: \
             anyone who can reach this port can cut the magnets' power, inject any fault, pause \
             or reset the rig. Serve on 127.0.0.1 and tunnel (ssh -L) unless the network is yours.",
            o.host, o.port
        )
    })
}

/// `HOST:PORT`, checked.
fn parse_addr(addr: &str) -> Result<(String, u16)> {
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| anyhow::anyhow!("--foxglove {addr}: expected HOST:PORT, e.g. 127.0.0.1:8765"))?;
    let port: u16 =
        port.parse().map_err(|_| anyhow::anyhow!("--foxglove {addr}: port `{port}` is not 0–65535"))?;
    if host.is_empty() {
        bail!("--foxglove {addr}: no host");
    }
    Ok((host.trim_matches(|c| c == '[' || c == ']').to_string(), port))
}

/// The `foxglove-bridge` tool's body: serves `rig_id` to Foxglove for `duration_s` (or until
/// killed), printing the bridge's report every `report_s` seconds.
pub fn bridge_job(
    z: &ZenohArgs,
    rig_id: &str,
    view: &ViewArgs,
    duration_s: Option<f64>,
    report_s: f64,
) -> Result<()> {
    let mut view = view.clone();
    view.foxglove.get_or_insert_with(|| "127.0.0.1:8765".into());
    let session = z.open()?;
    let bridge = view.start(&session, rig_id)?.expect("an address is set");
    let every = Duration::from_secs_f64(positive("--report-every", report_s)?);
    let end = duration_s
        .map(|d| positive("--duration", d).map(|d| Instant::now() + Duration::from_secs_f64(d)))
        .transpose()?;
    loop {
        let next = Instant::now() + every;
        let until = end.map_or(next, |e| e.min(next));
        std::thread::sleep(until.saturating_duration_since(Instant::now()));
        let r = bridge.report();
        eprintln!(
            "bridge: {} viewers, {} fast samples in, {} out; orbit views {}; publish→log p50 {:.0} µs p99 {:.0} µs; rejected {}; requests {} forwarded, {} refused{}",
            r.viewers,
            r.received.get("sample/fast").copied().unwrap_or(0),
            r.published.get("/flywheel/sample/fast").copied().unwrap_or(0),
            r.published.get("/flywheel/display/orbit_top").copied().unwrap_or(0),
            r.publish_to_log_p50_us,
            r.publish_to_log_p99_us,
            r.rejected,
            r.requests_forwarded,
            r.requests_refused,
            if r.described { "" } else { "; waiting for the rig's description" },
        );
        if end.is_some_and(|e| Instant::now() >= e) {
            break;
        }
    }
    out!("{}", serde_json::to_string_pretty(&bridge.stop())?);
    Ok(())
}

/// `foxglove-bridge --check ADDR`: connects to a bridge as a viewer, subscribes to every channel
/// for `seconds` of wall time and prints what it advertised and what arrived per topic. Fails
/// when nothing arrived.
pub fn check_job(addr: &str, seconds: f64, until: &[String]) -> Result<()> {
    use crate::view::viewer::{Got, Viewer};
    let (host, port) = parse_addr(addr)?;
    let until: Vec<(String, u64)> = until
        .iter()
        .map(|u| {
            let (t, n) =
                u.rsplit_once('=').with_context(|| format!("--check-until {u}: expected TOPIC=N"))?;
            let n = n.parse::<u64>().with_context(|| format!("--check-until {u}: N must be a count"))?;
            Ok((t.to_string(), n))
        })
        .collect::<Result<_>>()?;
    let v = Viewer::connect(&host, port, 1, 0, Duration::from_secs(10));
    let mut v = v.with_context(|| format!("--check {addr}"))?;
    let mut info: Vec<_> = v.info.iter().collect();
    info.sort();
    for (k, val) in info {
        out!("info {k}: {val}");
    }
    let topics: Vec<String> = v.channels.iter().map(|c| c.topic.clone()).collect();
    v.subscribe(&topics.iter().map(String::as_str).collect::<Vec<_>>())?;
    let mut counts: std::collections::BTreeMap<String, u64> = topics.iter().map(|t| (t.clone(), 0)).collect();
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(positive("--check-seconds", seconds)?);
    let reached = |c: &std::collections::BTreeMap<String, u64>| {
        !until.is_empty() && until.iter().all(|(t, n)| c.get(t).is_some_and(|&k| k >= *n))
    };
    while Instant::now() < end && !reached(&counts) {
        if let Some(Got::Data { topic, .. }) = v.next_message()? {
            *counts.entry(topic).or_default() += 1;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    for c in &v.channels {
        out!(
            "{:<36} {:<32} {:>7} messages ({:.0}/s)",
            c.topic,
            c.schema_name,
            counts[&c.topic],
            counts[&c.topic] as f64 / seconds
        );
    }
    let mut services: Vec<_> = v.services.keys().cloned().collect();
    services.sort();
    out!("services: {}", services.join(", "));
    v.close()?;
    if counts.values().all(|&n| n == 0) {
        bail!("--check {addr}: no message arrived in {seconds} s (is the rig running?)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{exposure_warning, ViewArgs};

    fn view(addr: &str, inject: bool, remote: bool) -> ViewArgs {
        ViewArgs {
            foxglove: Some(addr.into()),
            allow_inject: inject,
            allow_remote_inject: remote,
            display_hz: 200.0,
            trail: 100,
        }
    }

    #[test]
    fn the_view_listens_on_loopback_unless_told_and_injects_remotely_only_with_a_second_flag() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            view: ViewArgs,
        }
        // A bare --foxglove is loopback.
        let bare = Cli::try_parse_from(["x", "--foxglove"]).unwrap().view.options("r").unwrap().unwrap();
        assert_eq!((bare.host.as_str(), bare.port), ("127.0.0.1", 8765));
        // --allow-remote-inject means nothing without --allow-inject: named, not ignored.
        let e = Cli::try_parse_from(["x", "--foxglove", "--allow-remote-inject"]).err().unwrap().to_string();
        assert!(e.contains("--allow-inject"), "{e}");

        for addr in ["127.0.0.1:8765", "127.0.0.2:0", "[::1]:8765", "localhost:8765", "LOCALHOST:1"] {
            let o = view(addr, true, false).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(o.allow_inject && !o.remote_inject() && exposure_warning(&o).is_none(), "{addr}");
        }
        for addr in ["0.0.0.0:8765", "[::]:8765", "192.168.1.20:8765", "lab-host:8765", "[fe80::1]:9"] {
            let e = view(addr, true, false).options("r").expect_err(addr).to_string();
            assert!(e.contains("--allow-inject") && e.contains("--allow-remote-inject"), "{addr}: {e}");
            assert!(e.contains("not a loopback address"), "{addr}: {e}");
            let o = view(addr, true, true).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(o.remote_inject(), "{addr}");
            // Accepted, it says at start what that exposes.
            let w = exposure_warning(&o).unwrap_or_else(|| panic!("{addr}: no warning"));
            for what in ["no authentication", "cut the magnets' power", "reset the rig", &o.host] {
                assert!(w.contains(what), "{addr}: the warning does not say `{what}`: {w}");
            }
            // Without injection a remote view is only a view.
            let o = view(addr, false, false).options("r").unwrap_or_else(|e| panic!("{addr}: {e}")).unwrap();
            assert!(!o.allow_inject && !o.remote_inject(), "{addr}");
        }
    }
}
