//! Soak benchmark: an accelerated campaign (lockstep: as fast as controller and detector keep
//! up, every command applied on its tick) with the in-process reference detector.
//! Reports episodes and simulated seconds per wall second, and resident memory at the start,
//! after the first tenth of the episodes (zenoh and allocator warm-up) and at the end.
//!
//! `cargo bench --bench soak` (1,000 episodes; `-- --episodes 200` for fewer). Reports, never
//! asserts.

mod common;

use std::cell::RefCell;
use std::rc::Rc;
use std::time::Duration;

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::soak::campaign::Campaign;
use flywheel_hil::soak::{self, rss_mb, DetectorChoice, SoakOptions};
use flywheel_hil::transport::node;

fn main() {
    let n: u32 = common::arg("--episodes", 1000);
    let mut c = Campaign::load(None).unwrap();
    c.episodes = n;
    let schedule = c.schedule();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    let rss0 = rss_mb();
    let warm = Rc::new(RefCell::new(0.0));
    let w2 = warm.clone();
    let tenth = (n / 10).max(1) as u64;
    let trend = Rc::new(RefCell::new(Vec::new()));
    let t2 = trend.clone();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig: soak::RigPlace::Here,
        detector: DetectorChoice::Reference,
        detector_wait: Duration::from_secs(20),
        expect: Vec::new(),
        until: None,
        lease: Default::default(),
        progress: Box::new(move |p: &soak::Progress| {
            let done = p.done;
            if done == tenth {
                *w2.borrow_mut() = rss_mb();
            }
            if done % tenth == 0 {
                t2.borrow_mut().push(format!("{done}: {:.1}", rss_mb()));
            }
        }),
    };
    let r = soak::run(&p, &cfg, &schedule, c.seed, [rig, peer], opts).unwrap();
    let warm = *warm.borrow();
    println!(
        "{} episodes ({} with faults) in {:.1} s wall: {:.2} episodes/s; {:.1} s simulated, {:.3} simulated s per wall s",
        r.episodes,
        r.episodes - r.fault_free_episodes,
        r.wall_time_s,
        r.episodes as f64 / r.wall_time_s,
        r.simulated_time_s,
        r.simulated_time_s / r.wall_time_s
    );
    println!(
        "resident memory: start {rss0:.1} MB, after {tenth} episodes {warm:.1} MB, end {:.1} MB ({:+.1}% since episode {tenth})",
        r.rss_end_mb,
        100.0 * (r.rss_end_mb - warm) / warm
    );
    println!("resident memory by episode [MB]: {}", trend.borrow().join(", "));
    let det: u64 = r.classes.values().map(|c| c.detected).sum();
    let inj: u64 = r.classes.values().map(|c| c.injected).sum();
    println!("detected {det} of {inj} faults; {} false alarms", r.false_alarms);
}
