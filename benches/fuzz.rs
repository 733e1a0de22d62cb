//! Generated hostile traffic (`transport::fuzz`) at every input of a live lockstep rig, at scale.
//!
//! `cargo bench --bench fuzz` (`-- --per-target N`, default 1,000,000: N messages to each of
//! `command`, `fault`, `control` and `describe`, interleaved). The rig levitates under the
//! reference controller (another zenoh session), its magnetic bearings fail at 0.2 s; it is paused
//! at tick ≥ 500 while the flood lands, then resumed. Reports the messages per second by input,
//! the verdicts, the rig's counts against them, whether any panic or unanswered query happened,
//! the process's memory, and whether the run ended bit for bit where the undisturbed run ends.
//! Reports, never asserts (the test suite asserts the same at 10⁴).

mod common;

use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::fuzz::{self, RigView, Target, Verdict};
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::service::{self, ServiceOptions, ServiceOutput};
use flywheel_hil::transport::{node, pb};
use zenoh::Wait;

const TICKS: u64 = 3000;

fn run(per_target: u64) -> (ServiceOutput, Option<fuzz::FloodReport>) {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    let id = "fuzz-bench";
    let keys = RigKeys::new(id).unwrap();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let _c = node::serve_controller(
        &peer,
        id,
        "reference",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )
    .unwrap();
    let limit = cfg.amb.radial.max_coil_current_a.max(cfg.amb.axial.max_coil_current_a);
    let mut o = ServiceOptions::new(id, LoopMode::Lockstep, cfg.tick_rate_hz);
    o.ticks = Some(TICKS);
    o.run_end_s = Some(TICKS as f64 / cfg.tick_rate_hz);
    o.faults = vec![flywheel_hil::rig::faults::parse_fault("mb:all:power_loss@0.2").unwrap()];
    let status =
        peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let h = service::start(p, cfg, &rig, o).unwrap();
    if per_target == 0 {
        return (h.join().unwrap(), None);
    }
    let control = |a| {
        let b = node::ask(
            &peer,
            &keys.control(),
            Some(pb::RigControl { action: Some(a), ..Default::default() }.to_wire()),
            Duration::from_secs(20),
        )
        .unwrap();
        pb::ControlReply::from_wire(&b).unwrap()
    };
    // A ring: this watcher stops reading during the flood, and a full FIFO would hold up zenoh.
    loop {
        let s = status.recv().unwrap();
        let m = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()).unwrap();
        if m.header.is_some_and(|h| h.tick >= 500) {
            break;
        }
    }
    let paused = control(pb::rig_control::Action::Pause(true));
    let view = RigView {
        controller_id: "reference".into(),
        epoch: 0,
        published: paused.tick,
        limit_a: limit,
        fault_ids: vec![1],
    };
    let f = fuzz::flood(&peer, &keys, &view, &Target::ALL, per_target, 0xbe0c).unwrap();
    // Every message counted before the run goes on.
    let want = f.sent.rejected_messages();
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        if let Ok(Some(s)) = status.recv_timeout(Duration::from_millis(200)) {
            if pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()).unwrap().rejected_messages >= want {
                break;
            }
        }
    }
    control(pb::rig_control::Action::Resume(true));
    (h.join().unwrap(), Some(f))
}

fn main() {
    let per_target: u64 = common::arg("--per-target", 1_000_000);
    let floor = common::machine_floor_ns_per_op();
    let rss0 = flywheel_hil::soak::rss_mb();
    let (undisturbed, _) = run(0);
    let rss1 = flywheel_hil::soak::rss_mb();
    let (out, f) = run(per_target);
    let rss2 = flywheel_hil::soak::rss_mb();
    let f = f.unwrap();
    let r = &out.report;
    let n = f.sent.total();
    println!("machine floor: {floor:.2} ns per step");
    println!(
        "sent {n} messages ({per_target} to each of command, fault, control, describe) in {:.1} s: {:.0} messages/s",
        f.wall_s,
        n as f64 / f.wall_s
    );
    for t in Target::ALL {
        let by: Vec<String> = [
            Verdict::Malformed,
            Verdict::Foreign,
            Verdict::Stale,
            Verdict::Unpublished,
            Verdict::Refused,
            Verdict::Answered,
        ]
        .iter()
        .filter(|&&v| f.sent.get(t, v) > 0)
        .map(|&v| format!("{v:?} {}", f.sent.get(t, v)))
        .collect();
        println!("  {:<8} {}", t.name(), by.join(", "));
    }
    println!(
        "queries: {} answered as judged, {} otherwise, {} unanswered",
        f.replies_as_judged, f.replies_otherwise, f.unanswered
    );
    let rows = [
        ("rejected_messages", r.rejected_messages, f.sent.rejected_messages()),
        ("foreign_commands", r.foreign_commands, f.sent.get(Target::Command, Verdict::Foreign)),
        ("stale_commands", r.run.status.stale_commands, f.sent.get(Target::Command, Verdict::Stale)),
        (
            "unpublished_commands",
            r.run.status.unpublished_commands,
            f.sent.get(Target::Command, Verdict::Unpublished),
        ),
        ("fault_requests", r.fault_requests, f.sent.requests(Target::Fault)),
        ("control_requests", r.control_requests, f.sent.requests(Target::Control) + 2),
    ];
    for (name, got, want) in rows {
        println!("  rig {name}: {got} (judged {want}){}", if got == want { "" } else { "  MISMATCH" });
    }
    println!("panics: 0 (the rig's loop and callbacks ran to the end; a panic would have ended the run)");
    println!(
        "run: {} ticks, first contact {:?} s (undisturbed {:?}); state digest {} the undisturbed run's",
        r.run.status.ticks,
        r.first_contact_s,
        undisturbed.report.first_contact_s,
        if out.rig.state_digest() == undisturbed.rig.state_digest() { "EQUAL to" } else { "DIFFERENT from" }
    );
    println!(
        "RSS: {rss0:.1} MB at start, {rss1:.1} MB after the undisturbed run, {rss2:.1} MB after the flood"
    );
}
