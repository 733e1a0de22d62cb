//! The Foxglove bridge's cost, measured against the machine in the same run.
//!
//! `cargo bench --bench bridge` (default 20 s per phase; `-- --seconds 5` for a shorter run).
//! The rig runs in real time at 10 kHz in this process, the reference controller and the bridge
//! (`foxglove-bridge`, default decimation 200 Hz) each in their own process. Phases of equal
//! length with 0, 1 and 3 viewers connected (each subscribed to every topic, as a layout is); per
//! phase:
//! - the bridge process's CPU use (user + system time over wall time, from /proc), beside that of
//!   a process subscribed to the same streams that does nothing with them (zenoh's own cost);
//! - the floor: rig publish → a plain zenoh subscriber in this process (header wall time to
//!   arrival), the path every zenoh participant pays;
//! - rig publish → viewer receive for the fast samples shown, and what the bridge adds over the
//!   floor (same clock: one machine).
//!
//! Reports, never asserts.

mod common;

use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::service::{self, ServiceOptions};
use flywheel_hil::transport::{keys::RigKeys, node, pb};
use flywheel_hil::view::display;
use flywheel_hil::view::viewer::{Got, Viewer};
use hdrhistogram::Histogram;
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn wall_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000, 3).unwrap()
}

fn pct(h: &Histogram<u64>) -> String {
    if h.is_empty() {
        return "no samples".into();
    }
    format!(
        "p50 {} µs, p99 {} µs, max {} µs (n = {})",
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.99),
        h.max(),
        h.len()
    )
}

/// User + system CPU time of a process [s], from /proc/<pid>/stat.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name (which may hold spaces) start after the last ')'.
    let rest = stat.rsplit_once(')').map_or("", |x| x.1);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of the whole line: 11 and 12 after the ')'.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (ticks(11) + ticks(12)) / hz
}

/// Microseconds since the fast sample in `data` was published.
fn age_us(data: &[u8]) -> Option<u64> {
    let h = pb::FastSample::from_wire(data).ok()?.header?;
    Some(((wall_ns() - h.wall_time_unix_ns) / 1000).max(1) as u64)
}

/// The floor of the bridge's CPU use: a process that subscribes to every stream of the rig, as
/// the bridge does, and does nothing with them. Runs until killed.
fn null_subscriber(ep: &str) {
    let s = node::open(node::loopback_config(&[], &[ep.to_string()]).unwrap()).unwrap();
    let keys = RigKeys::new("bench").unwrap();
    let _sub = s.declare_subscriber(keys.all_samples()).callback(|_| {}).wait().unwrap();
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--null-subscriber") {
        null_subscriber(&args[i + 1]);
        return;
    }
    let secs: f64 = common::arg("--seconds", 20.0);
    let rate = 10_000.0;
    let phases = [0usize, 1, 3];
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let ws_port = free_port();
    let rig_session = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["controller", "--rig-id", "bench", "--connect", &ep])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut bridge = Command::new(env!("CARGO_BIN_EXE_foxglove-bridge"))
        .args(["--rig-id", "bench", "--connect", &ep, "--foxglove", &format!("127.0.0.1:{ws_port}")])
        .args(["--report-every", "1000"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut null = Command::new(std::env::current_exe().unwrap())
        .args(["--null-subscriber", &ep])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new("bench", LoopMode::Realtime, cfg.tick_rate_hz);
    o.ticks = Some(((phases.len() as f64 * (secs + 2.0) + 4.0) * rate) as u64);
    let rig = service::start(p, cfg, &rig_session, o).unwrap();

    // The floor: a plain zenoh subscriber on its own session, like any participant.
    let floor_session = node::open(node::loopback_config(&[], std::slice::from_ref(&ep)).unwrap()).unwrap();
    let floor = Arc::new(Mutex::new(hist()));
    let f2 = floor.clone();
    let keys = RigKeys::new("bench").unwrap();
    let _floor_sub = floor_session
        .declare_subscriber(keys.fast_sample())
        .callback(move |s| {
            if let Some(us) = age_us(&s.payload().to_bytes()) {
                let _ = f2.lock().unwrap().record(us);
            }
        })
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    println!("== bridge at the default decimation (200 Hz), rig real time 10 kHz, {secs} s per phase ==");
    let topics: Vec<String> = display::all_topics().into_iter().map(|(t, _)| t).collect();
    for &n in &phases {
        let stop = Arc::new(AtomicBool::new(false));
        let viewers: Vec<_> = (0..n)
            .map(|_| {
                let (stop, topics) = (stop.clone(), topics.clone());
                std::thread::spawn(move || {
                    let mut v =
                        Viewer::connect("127.0.0.1", ws_port, topics.len(), 2, Duration::from_secs(20))
                            .unwrap();
                    let t: Vec<&str> = topics.iter().map(String::as_str).collect();
                    v.subscribe(&t).unwrap();
                    let (mut h, mut msgs) = (hist(), 0u64);
                    while !stop.load(Ordering::Relaxed) {
                        if let Ok(Some(Got::Data { topic, data })) = v.next_message() {
                            msgs += 1;
                            if topic == "/flywheel/sample/fast" {
                                if let Some(us) = age_us(&data) {
                                    let _ = h.record(us);
                                }
                            }
                        }
                    }
                    (h, msgs)
                })
            })
            .collect();
        std::thread::sleep(Duration::from_secs(2));
        floor.lock().unwrap().reset();
        let (c0, n0, t0) = (cpu_s(bridge.id()), cpu_s(null.id()), Instant::now());
        std::thread::sleep(Duration::from_secs_f64(secs));
        let (c1, n1, wall) = (cpu_s(bridge.id()), cpu_s(null.id()), t0.elapsed().as_secs_f64());
        stop.store(true, Ordering::Relaxed);
        let results: Vec<_> = viewers.into_iter().map(|t| t.join().unwrap()).collect();
        let floor_h = floor.lock().unwrap().clone();
        println!("-- {n} viewer(s) --");
        println!(
            "  bridge CPU: {:.1}% of one core ({:.2} s in {:.1} s); floor, a process subscribed to the same streams doing nothing: {:.1}%",
            100.0 * (c1 - c0) / wall,
            c1 - c0,
            wall,
            100.0 * (n1 - n0) / wall
        );
        println!("  floor, rig publish → zenoh subscriber: {}", pct(&floor_h));
        for (i, (h, msgs)) in results.iter().enumerate() {
            println!(
                "  viewer {i}: {msgs} messages ({:.0}/s); rig publish → viewer: {}; added over the floor p50 {} µs, p99 {} µs",
                *msgs as f64 / (secs + 2.0),
                pct(h),
                h.value_at_quantile(0.5) as i64 - floor_h.value_at_quantile(0.5) as i64,
                h.value_at_quantile(0.99) as i64 - floor_h.value_at_quantile(0.99) as i64,
            );
        }
    }
    let report = rig.join().unwrap().report;
    println!(
        "rig: achieved {:.0} Hz, overruns {} of {} ticks (the rig's {}), TET CPU p50 {:.1} µs p99 {:.1} µs",
        report.run.achieved_rate_hz,
        report.run.status.overruns,
        report.run.status.ticks,
        report.run.status.overruns_rig,
        report.run.tet_cpu.p50_us,
        report.run.tet_cpu.p99_us
    );
    for c in [&mut ctl, &mut bridge, &mut null] {
        let _ = c.kill();
        let _ = c.wait();
    }
}
