//! Long-run health of the rig service under a soak campaign: resident memory, the loop's TET p99,
//! queue depths and dropped outputs against wall time.
//!
//! `cargo bench --bench health` (`-- --minutes M`, default 125; `--rate R` the most episodes per
//! wall second the campaign is sized for, default 10; `--sample-s S`, default 10; `--out DIR`,
//! default `target/health`). Runs lockstep soak episodes of the bundled `config/campaign.toml` for
//! M minutes of wall time (at most M × 60 × R of them) against a rig serving in its own process
//! (`flywheel-hil serve`), with the reference controller and detector in this one, samples the
//! rig's resident memory and status every S seconds, writes `health.csv` and `health.png`, and prints
//! the figures the targets are judged by: RSS flat within 5% after warm-up, no growing queue, TET
//! p99 of the last ten minutes within 10% of the first ten's. The machine's floor is measured
//! before and after, so that a change of the shared machine's speed shows beside the TET.
//! Reports, never asserts.

mod common;

use std::cell::RefCell;
use std::rc::Rc;
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::soak::campaign::Campaign;
use flywheel_hil::soak::health::{self, HealthMonitor};
use flywheel_hil::soak::{self, DetectorChoice, SoakOptions};
use flywheel_hil::transport::node;

fn main() {
    let minutes: f64 = common::arg("--minutes", 125.0);
    let rate: f64 = common::arg("--rate", 10.0);
    let sample_s: f64 = common::arg("--sample-s", 10.0);
    let out = std::path::PathBuf::from(common::arg("--out", "target/health".to_string()));
    std::fs::create_dir_all(&out).unwrap();
    let floor_start = common::machine_floor_ns_per_op();
    let mut c = Campaign::load(None).unwrap();
    c.episodes = (minutes * 60.0 * rate).ceil().max(1.0) as u32;
    let schedule = c.schedule();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    // The rig serves in a process of its own, so that the memory sampled is the rig's alone (this
    // process holds the campaign's schedule and every episode's record for the score).
    let mut rig = std::process::Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["serve", "--mode", "lockstep", "--rig-id", "soak-health", "--listen", &ep])
        .args(["--command-timeout", "5"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // The rig listens once it has built its physics: connect after that.
    common::wait_listening(port, "the rig process");
    // One session for the runner, the controller and the detector: zenoh peers do not route
    // between other peers, and the runner must hear the detector's alarms.
    let session = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    let monitor =
        Rc::new(RefCell::new(HealthMonitor::start(&session, "soak-health").unwrap().of_process(rig.id())));
    let m2 = monitor.clone();
    let mut next = Instant::now();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig: soak::RigPlace::Remote(vec!["soak-health".into()]),
        detector: DetectorChoice::Reference,
        detector_wait: Duration::from_secs(20),
        expect: Vec::new(),
        until: Some(Instant::now() + Duration::from_secs_f64(minutes * 60.0)),
        lease: Default::default(),
        progress: Box::new(move |p: &soak::Progress| {
            let done = p.done;
            if Instant::now() < next {
                return;
            }
            next += Duration::from_secs_f64(sample_s);
            let s = m2.borrow_mut().sample(done);
            eprintln!(
                "{:6.1} min: {done} episodes, RSS {:.1} MB, TET p99 {:.0} µs, queues {}/{}, dropped {}",
                s.t_s / 60.0,
                s.rss_mb,
                s.tet_p99_us,
                s.outbox_depth_max,
                s.answer_queue_depth_max,
                s.dropped_outputs
            );
        }),
    };
    let r = soak::run(&p, &cfg, &schedule, c.seed, [session.clone(), session], opts).unwrap();
    let _ = rig.kill();
    let _ = rig.wait();
    println!("this process (campaign and scorer): RSS {:.1} MB at the end", soak::rss_mb());
    let floor_end = common::machine_floor_ns_per_op();
    let samples = monitor.borrow().samples.clone();
    health::write(&out, &samples).unwrap();
    let h = health::summarize(&samples);
    println!("machine floor: {floor_start:.2} ns per step before, {floor_end:.2} after");
    println!(
        "{} episodes in {:.1} min of wall time ({:.2} per s), {} samples every {sample_s} s",
        r.episodes,
        h.wall_s / 60.0,
        r.episodes as f64 / r.wall_time_s,
        h.samples
    );
    println!(
        "RSS: {:.1} MB after the warm-up ({:.0} s), {:.1} MB at the end; largest departure after warm-up {:.2}%",
        h.rss_warm_mb, h.span_s, h.rss_end_mb, h.rss_max_departure_pct
    );
    println!(
        "TET p99 (median of 0.1 s windows): first {:.0} s {:.1} µs, last {:.0} s {:.1} µs, last/first {:.3}",
        h.span_s, h.tet_p99_first_us, h.span_s, h.tet_p99_last_us, h.tet_p99_ratio
    );
    println!(
        "deepest queues, first / last span: outbox {} / {}, answers {} / {}; dropped outputs {}",
        h.outbox_depth_first,
        h.outbox_depth_last,
        h.answer_depth_first,
        h.answer_depth_last,
        h.dropped_outputs
    );
    let misses = h.misses();
    println!("targets: {}", if misses.is_empty() { "all met".to_string() } else { misses.join("; ") });
    println!("wrote {} and {}", out.join("health.csv").display(), out.join("health.png").display());
}
