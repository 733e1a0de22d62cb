//! The rig on zenoh in real time, measured against the machine in the same run.
//!
//! `cargo bench --bench network` (default 60 s per rate; `-- --seconds 10` for a shorter run).
//! At `--rate` (10 kHz), each run `--seconds` long, with the reference controller in another
//! process (`flywheel-hil controller`):
//! - a spin-loop stall probe (how often this machine deschedules a busy thread);
//! - a bare zenoh ping-pong between this process and a child process at the tick rate, on the same
//!   QoS as the fast path (express, real-time priority): the transport's own round trip; and the
//!   same on zenoh's low-latency unicast transport (`transport/unicast/lowlatency`, QoS off on
//!   both ends), the setting a zenoh link could take instead;
//! - the rig paced (`--paced-delay`, 3): the real-time factor, the time spent waiting for the
//!   controller and its share of each tick;
//! - the rig in real time at each delay of `--delays` (1,2,3), on each link of `--links`
//!   (zenoh,udp; zenoh-unix too on request: the fast path on zenoh over TCP, the UDP datagrams
//!   with the rig polling its socket and the controller blocking in the OS, or zenoh over a unix
//!   socket), one after the other in the same run: the share of due
//!   commands on time, the late-command streaks, whether the run stayed valid under the overload
//!   policy (it runs on to the end either way), overruns, task execution time and round trip.
//!
//! `--poll-slack-us` (150) sets how much of each wait the loop polls instead of sleeping.
//! Reports, never asserts.

mod common;

use std::process::{Command, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::node;
use flywheel_hil::transport::service::{self, ServiceOptions};
use hdrhistogram::Histogram;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

fn pct(h: &Histogram<u64>) -> String {
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
    format!(
        "p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs (n = {})",
        us(0.5),
        us(0.99),
        us(0.999),
        h.max() as f64 / 1e3,
        h.len()
    )
}

/// Busy-reads the clock for `secs`; counts the gaps over 1 ms and 10 ms.
fn stall_probe(secs: f64) -> (u64, u64, f64) {
    let start = Instant::now();
    let mut last = start;
    let (mut over1, mut over10, mut worst) = (0u64, 0u64, 0f64);
    while start.elapsed().as_secs_f64() < secs {
        let now = Instant::now();
        let gap = (now - last).as_secs_f64() * 1e3;
        if gap > 1.0 {
            over1 += 1;
        }
        if gap > 10.0 {
            over10 += 1;
        }
        worst = worst.max(gap);
        last = now;
    }
    (over1, over10, worst)
}

/// A loopback session's configuration, on the low-latency transport when asked (which both ends
/// must share: it has no QoS).
fn bench_config(listen: &[String], connect: &[String], lowlatency: bool) -> zenoh::Config {
    let mut c = node::loopback_config(listen, connect).unwrap();
    if lowlatency {
        c.insert_json5("transport/unicast/lowlatency", "true").unwrap();
        c.insert_json5("transport/unicast/qos/enabled", "false").unwrap();
    }
    c
}

/// The child side of the ping-pong: echoes every ping until killed.
fn pong(ep: &str, lowlatency: bool) {
    let s = node::open(bench_config(&[], &[ep.to_string()], lowlatency)).unwrap();
    let p = s
        .declare_publisher("bench/pong")
        .priority(Priority::RealTime)
        .congestion_control(CongestionControl::Drop)
        .express(true)
        .wait()
        .unwrap();
    let _sub = s
        .declare_subscriber("bench/ping")
        .callback(move |m| {
            let _ = p.put(m.payload().clone()).wait();
        })
        .wait()
        .unwrap();
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// A unix-socket endpoint in the temporary directory, unique to this process and call.
fn unix_endpoint() -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = std::env::temp_dir().join(format!("flywheel-bench-{}-{n}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    format!("unixsock-stream/{}", path.display())
}

/// Pings at `rate_hz` for `secs` over TCP on loopback, or over a unix socket; returns the
/// round-trip histogram [ns] and lost pings.
fn ping_pong(rate_hz: f64, secs: f64, lowlatency: bool, unix: bool) -> (Histogram<u64>, u64) {
    let ep = if unix { unix_endpoint() } else { free_endpoint() };
    let s = node::open(bench_config(std::slice::from_ref(&ep), &[], lowlatency)).unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--pong", &ep])
        .args(lowlatency.then_some("--lowlatency"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let got = Arc::new((Mutex::new(None::<u64>), Condvar::new()));
    let g2 = got.clone();
    let _sub = s
        .declare_subscriber("bench/pong")
        .callback(move |m| {
            let b = m.payload().to_bytes();
            if b.len() == 8 {
                let n = u64::from_le_bytes(b[..8].try_into().unwrap());
                *g2.0.lock().unwrap() = Some(n);
                g2.1.notify_all();
            }
        })
        .wait()
        .unwrap();
    let p = s
        .declare_publisher("bench/ping")
        .priority(Priority::RealTime)
        .congestion_control(CongestionControl::Drop)
        .express(true)
        .wait()
        .unwrap();
    // Ping 0 until the echo path works (the child needs a moment to connect).
    let start = Instant::now();
    while got.0.lock().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(20), "the pong process never answered");
        let _ = p.put(0u64.to_le_bytes().to_vec()).wait();
        std::thread::sleep(Duration::from_millis(20));
    }
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut h = Histogram::<u64>::new_with_bounds(1, 100_000_000_000, 3).unwrap();
    let mut lost = 0u64;
    let n = (secs * rate_hz) as u64;
    let mut deadline = Instant::now() + period;
    for i in 1..=n {
        let t0 = Instant::now();
        let _ = p.put(i.to_le_bytes().to_vec()).wait();
        // Wait for this ping's echo until the next deadline (like a tick waiting for its answer).
        let mut g = got.0.lock().unwrap();
        loop {
            if g.is_some_and(|v| v >= i) {
                let _ = h.record((t0.elapsed().as_nanos() as u64).max(1));
                break;
            }
            let now = Instant::now();
            if now >= deadline + period * 20 {
                lost += 1;
                break;
            }
            g = got.1.wait_timeout(g, deadline + period * 20 - now).unwrap().0;
        }
        drop(g);
        let now = Instant::now();
        deadline = if now > deadline { now + period } else { deadline + period };
        while Instant::now() < deadline {
            std::thread::yield_now();
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    (h, lost)
}

/// The link a rig run's fast path takes.
#[derive(Clone, Copy, PartialEq)]
enum Link {
    /// zenoh over TCP on loopback.
    Zenoh,
    /// zenoh over a unix socket.
    ZenohUnix,
    /// The UDP datagrams at two free loopback ports.
    Udp,
}

impl Link {
    fn name(self) -> &'static str {
        match self {
            Link::Zenoh => "zenoh",
            Link::ZenohUnix => "zenoh-unix",
            Link::Udp => "udp",
        }
    }
}

/// The rig at `rate_hz` in `mode` for `secs` with the reference controller in another process,
/// at delay `d`, its fast path on `link`; `set` adds config overrides (to both).
fn rig_run(
    rate_hz: f64,
    secs: f64,
    mode: LoopMode,
    d: u32,
    link_kind: Link,
    extra: &[String],
) -> service::ServiceReport {
    let udp = link_kind == Link::Udp;
    let ep = if link_kind == Link::ZenohUnix { unix_endpoint() } else { free_endpoint() };
    let mut set = vec![format!("rig.tick_rate_hz={rate_hz}"), format!("rig.command_delay_ticks={d}")];
    let free_udp = || std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let link = udp.then(|| {
        let (bind, controller) = (free_udp(), free_udp());
        set.push(format!("rig.udp.bind=\"{bind}\""));
        set.push(format!("rig.udp.controller=\"{controller}\""));
        service::UdpLinkOptions { bind, controller, allow_remote: false }
    });
    set.extend(extra.iter().cloned());
    let (p, cfg) = config::load_rig(None, &set).unwrap();
    let p = config::with_case(&p, "I-3", &set).unwrap();
    let s = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"));
    ctl.args(["controller", "--rig-id", "bench", "--connect", &ep]);
    if udp {
        ctl.args(["--link", "udp"]);
    }
    for x in &set {
        ctl.args(["--set", x]);
    }
    let mut ctl = ctl.stdout(Stdio::null()).spawn().unwrap();
    let mut o = ServiceOptions::new("bench", mode, cfg.tick_rate_hz);
    o.ticks = Some((secs * rate_hz) as u64);
    let slack_us: f64 = common::arg("--poll-slack-us", 150.0);
    o.poll_slack = Duration::from_secs_f64(slack_us * 1e-6);
    o.udp = link;
    let out = service::start(p, cfg, &s, o).unwrap().join().unwrap();
    let _ = ctl.kill();
    let _ = ctl.wait();
    out.report
}

/// Late streaks counted in bands of length: 1, 2, 3–5, 6–10, 11–100, > 100.
fn streaks(m: &std::collections::BTreeMap<u64, u64>) -> String {
    if m.is_empty() {
        return "none".into();
    }
    let bands = [
        (1, 1, "1"),
        (2, 2, "2"),
        (3, 5, "3–5"),
        (6, 10, "6–10"),
        (11, 100, "11–100"),
        (101, u64::MAX, "> 100"),
    ];
    bands
        .iter()
        .map(|&(lo, hi, name)| (name, m.range(lo..=hi).map(|(_, n)| n).sum::<u64>()))
        .filter(|&(_, n)| n > 0)
        .map(|(name, n)| format!("{name}: {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn t(p: &service::Percentiles) -> String {
    format!(
        "p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        p.p50_us, p.p99_us, p.p999_us, p.max_us
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--pong") {
        pong(&args[i + 1], args.iter().any(|a| a == "--lowlatency"));
        return;
    }
    let secs: f64 = common::arg("--seconds", 60.0);
    let rate: f64 = common::arg("--rate", 10_000.0);
    let delays: String = common::arg("--delays", "1,2,3".to_string());
    let delays: Vec<u32> =
        delays.split(',').map(|d| d.trim().parse().expect("--delays: a list of integers")).collect();
    let paced_d: u32 = common::arg("--paced-delay", 3);
    let links: String = common::arg("--links", "zenoh,udp".to_string());
    let links: Vec<Link> = links
        .split(',')
        .map(|l| match l.trim() {
            "zenoh" => Link::Zenoh,
            "zenoh-unix" => Link::ZenohUnix,
            "udp" => Link::Udp,
            other => panic!("--links: `{other}` is none of zenoh, zenoh-unix, udp"),
        })
        .collect();
    println!("== {rate:.0} Hz, {secs} s a run ==");
    let (o1, o10, worst) = stall_probe(secs.min(10.0));
    println!(
        "stall probe ({:.0} s busy loop): {:.1} gaps > 1 ms per second, {:.2} > 10 ms per second, worst {worst:.1} ms",
        secs.min(10.0),
        o1 as f64 / secs.min(10.0),
        o10 as f64 / secs.min(10.0)
    );
    let (h, lost) = ping_pong(rate, secs, false, false);
    println!("bare zenoh ping-pong at {rate:.0} Hz: {} ; {lost} lost", pct(&h));
    let (hl, lost_l) = ping_pong(rate, secs, true, false);
    println!("the same on the low-latency transport (QoS off): {} ; {lost_l} lost", pct(&hl));
    let (hu, lost_u) = ping_pong(rate, secs, false, true);
    println!("the same over a unix socket (the rig's settings): {} ; {lost_u} lost", pct(&hu));
    let (hul, lost_ul) = ping_pong(rate, secs, true, true);
    println!("over a unix socket on the low-latency transport: {} ; {lost_ul} lost", pct(&hul));

    // Paced: lockstep never ahead of the wall; what real-time factor the machine gives.
    let r = rig_run(rate, secs, LoopMode::Paced, paced_d, Link::Zenoh, &[]);
    println!(
        "paced, d = {paced_d}: real-time factor {:.3} ({} ticks in {:.1} s wall); late commands {}; first contact {:?}",
        r.run.realtime_factor, r.run.status.ticks, r.wall_time_s, r.run.status.late_commands, r.first_contact_s
    );
    println!(
        "  waiting for the controller: {:.1} s in all, {:.1}% of the wall; per tick {}; share of a tick p50 {:.1}%, p99 {:.1}%",
        r.run.status.controller_wait_s,
        100.0 * r.run.status.controller_wait_s / r.wall_time_s.max(1e-9),
        t(&r.run.controller_wait),
        r.run.controller_share_p50_pct,
        r.run.controller_share_p99_pct
    );
    println!("  TET wall: {}; thread CPU: {}", t(&r.run.tet_wall), t(&r.run.tet_cpu));
    println!("  command round trip: {}", t(&r.run.round_trip));

    // Real time at each delay on each link, with the policy's verdict but running on to the end.
    for (&d, &kind) in delays.iter().flat_map(|d| links.iter().map(move |l| (d, l))) {
        let on_invalid = ["rig.overload.on_invalid=\"continue\"".to_string()];
        let r = rig_run(rate, secs, LoopMode::Realtime, d, kind, &on_invalid);
        let link = kind.name();
        let due = r.run.status.commands_due.max(1) as f64;
        let on_time = (r.run.status.commands_on_time + r.run.status.commands_waited) as f64 / due;
        println!(
            "realtime, {link}, d = {d}: on time {:.4}% ({} at the tick's start, {} within the {:.0} µs wait, {} late of {}); valid under the policy: {}{}",
            100.0 * on_time,
            r.run.status.commands_on_time,
            r.run.status.commands_waited,
            r.tick_rate_hz.recip() * 0.25e6,
            r.run.status.late_commands,
            r.run.status.commands_due,
            r.run.status.valid,
            r.run.status.invalid_reason.as_deref().map(|w| format!(" ({w})")).unwrap_or_default(),
        );
        println!(
            "  late streaks by length: {}; longest {}; late arrivals {}",
            streaks(&r.run.late_streaks),
            r.run.status.max_late_streak,
            r.run.status.late_arrivals
        );
        let ticks = r.run.status.ticks.max(1) as f64;
        println!(
            "  {} ticks, achieved {:.0} Hz; overruns {:.2}% (the rig's {:.3}%), longest streak {}, worst lag {:.0} µs",
            r.run.status.ticks,
            r.run.achieved_rate_hz,
            100.0 * r.run.status.overruns as f64 / ticks,
            100.0 * r.run.status.overruns_rig as f64 / ticks,
            r.run.status.max_overrun_streak,
            r.run.status.max_lag_us
        );
        println!("  TET wall: {}; round trip: {}", t(&r.run.tet_wall), t(&r.run.round_trip));
        println!(
            "  round trip vs bare: p50 ×{:.2}, p99 ×{:.2}; watchdog events {}; first contact {:?}",
            r.run.round_trip.p50_us / (h.value_at_quantile(0.5) as f64 / 1e3),
            r.run.round_trip.p99_us / (h.value_at_quantile(0.99) as f64 / 1e3),
            r.watchdog_events,
            r.first_contact_s
        );
    }
}
