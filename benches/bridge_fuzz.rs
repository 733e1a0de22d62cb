//! The Foxglove bridge under hostile service calls: how many it refuses or answers per second,
//! and that it never panics.
//!
//! `cargo bench --bench bridge_fuzz` (default 100 000 calls and 10 000 malformed frames;
//! `-- --calls N --frames N --seed S`). A rig waiting for its controller and the bridge (no
//! `allow_inject`) run in this process on loopback zenoh; one viewer calls the bridge's two
//! services in turn with what `tests/bridge_fuzz/mod.rs` makes from the seed (random bytes, random
//! JSON, mutated valid requests), each call waiting for its answer; then a raw connection sends
//! malformed WebSocket frames. Reports calls per second, the bridge's counters, the rig's state
//! before and after, and the panics seen (any panic in the process, the SDK's tasks included).

#[path = "../tests/bridge_fuzz/mod.rs"]
mod bridge_fuzz;
mod common;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::service::{self, ServiceOptions};
use flywheel_hil::transport::{keys::RigKeys, node, pb};
use flywheel_hil::view::bridge::{Bridge, BridgeOptions, CONTROL_SERVICE, FAULT_SERVICE};
use flywheel_hil::view::display;
use flywheel_hil::view::viewer::Viewer;

static PANICS: AtomicU64 = AtomicU64::new(0);

fn state(s: &zenoh::Session, keys: &RigKeys) -> (pb::ControlReply, pb::FaultReply) {
    let q = pb::RigControl { action: Some(pb::rig_control::Action::Query(true)), ..Default::default() };
    let c = node::ask(s, &keys.control(), Some(q.to_wire()), Duration::from_secs(10)).expect("control query");
    let l = pb::FaultRequest { action: Some(pb::fault_request::Action::List(true)) };
    let f = node::ask(s, &keys.fault(), Some(l.to_wire()), Duration::from_secs(10)).expect("fault list");
    (
        pb::ControlReply::from_wire(c.as_slice()).expect("a ControlReply"),
        pb::FaultReply::from_wire(f.as_slice()).expect("a FaultReply"),
    )
}

fn main() {
    let calls: u64 = common::arg("--calls", 100_000);
    let frames: u64 = common::arg("--frames", 10_000);
    let seed: u64 = common::arg("--seed", 0x5eed_f1a7);
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        PANICS.fetch_add(1, Ordering::SeqCst);
        previous(info);
    }));

    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new("fuzz", LoopMode::Free, cfg.tick_rate_hz);
    o.arm_timeout = Duration::from_secs(3600);
    let h = service::start(p, cfg, &rig, o).unwrap();
    let b =
        Bridge::start(&peer, BridgeOptions { rig_id: "fuzz".into(), port: 0, ..Default::default() }).unwrap();
    let keys = RigKeys::new("fuzz").unwrap();
    let before = state(&peer, &keys);

    let mut v =
        Viewer::connect("127.0.0.1", b.port(), display::all_topics().len(), 2, Duration::from_secs(20))
            .expect("a viewer");
    let ids: Vec<u32> = v.services.values().copied().collect();
    let mut fuzz = bridge_fuzz::Fuzz::new(seed);
    let (mut ok, mut refused, mut bytes) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    for i in 0..calls {
        let service = if i % 2 == 0 { FAULT_SERVICE } else { CONTROL_SERVICE };
        let (encoding, payload) = fuzz.payload();
        bytes += payload.len() as u64;
        match v.call(service, &encoding, &payload, Duration::from_secs(20)).expect("the bridge answers") {
            Ok(_) => ok += 1,
            Err(_) => refused += 1,
        }
    }
    let call_s = start.elapsed().as_secs_f64();

    let mut raw = bridge_fuzz::Raw::connect(b.port()).expect("a raw connection");
    let mut closed = 0u64;
    let start = Instant::now();
    for i in 0..frames {
        if raw.send_and_sometimes_drain(fuzz.frame(&ids), i, 50).is_err() {
            closed += 1;
            raw = bridge_fuzz::Raw::connect(b.port()).expect("the bridge still takes connections");
        }
    }
    let frame_s = start.elapsed().as_secs_f64();
    let still =
        v.call(FAULT_SERVICE, "json", br#"{"list": true}"#, Duration::from_secs(20)).expect("answers");
    let after = state(&peer, &keys);
    let r = b.stop();
    h.stop();
    let rig_report = h.join().expect("the rig ran").report;

    println!("bridge fuzz (seed {seed:#x}), allow_inject off, rig waiting for its controller");
    println!(
        "  {calls} service calls ({:.1} MB of payload) in {call_s:.2} s: {:.0} calls/s, {:.0} µs per call",
        bytes as f64 / 1e6,
        calls as f64 / call_s,
        call_s * 1e6 / calls as f64
    );
    println!(
        "  answered ok {ok}, refused {refused}; bridge: forwarded {}, refused {}",
        r.requests_forwarded, r.requests_refused
    );
    println!(
        "  {frames} malformed frames in {frame_s:.2} s ({:.0} frames/s, the replies read after every 50); {closed} connections closed by the server",
        frames as f64 / frame_s
    );
    println!("  a valid list afterwards: {}", if still.is_ok() { "answered" } else { "REFUSED" });
    println!(
        "  rig unchanged: {}; rig saw {} fault + {} control requests (bridge forwarded {} + 4 direct)",
        after == before,
        rig_report.fault_requests,
        rig_report.control_requests,
        r.requests_forwarded
    );
    println!("  panics: {}", PANICS.load(Ordering::SeqCst));
}
