//! The Foxglove bridge's services under hostile input: a seeded generator (`bridge_fuzz`) calls
//! them with random bytes, random JSON and mutated valid requests, and sends malformed protocol
//! frames, against a bridge without `allow_inject` serving a rig that waits for its controller.
//! A test binary of its own: the panic count is the whole process's, so only the bridge (and this
//! test) can add to it. Loopback only, every wait bounded.

use std::time::Duration;

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::service::{self, ServiceOptions};
use flywheel_hil::transport::{node, pb};
use flywheel_hil::view::bridge::{Bridge, BridgeOptions, BridgeReport, CONTROL_SERVICE, FAULT_SERVICE};
use flywheel_hil::view::{display, viewer};

mod bridge_fuzz;

struct Net {
    rig: zenoh::Session,
    peer: zenoh::Session,
}

fn net() -> Net {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    Net { rig, peer }
}

/// A viewer with every channel and both services advertised.
fn viewer(port: u16) -> viewer::Viewer {
    viewer::Viewer::connect("127.0.0.1", port, display::all_topics().len(), 2, Duration::from_secs(20))
        .unwrap()
}

/// Calls `service`; Err is the bridge's (or the SDK's) refusal.
fn call(
    v: &mut viewer::Viewer,
    service: &str,
    encoding: &str,
    payload: &[u8],
) -> Result<(String, Vec<u8>), String> {
    v.call(service, encoding, payload, Duration::from_secs(20)).expect("the bridge answers")
}

/// Panics anywhere in this process (the bridge's threads and the SDK's tasks included) since
/// the hook was installed.
fn count_panics() -> &'static std::sync::atomic::AtomicU64 {
    static PANICS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            PANICS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            previous(info);
        }));
    });
    &PANICS
}

/// The rig's state and fault table, asked on zenoh directly (not through the bridge).
fn rig_state(s: &zenoh::Session, id: &str) -> (pb::ControlReply, pb::FaultReply) {
    let keys = flywheel_hil::transport::keys::RigKeys::new(id).unwrap();
    let q = pb::RigControl { action: Some(pb::rig_control::Action::Query(true)), ..Default::default() };
    let c = node::ask(s, &keys.control(), Some(q.to_wire()), Duration::from_secs(10)).unwrap();
    let l = pb::FaultRequest { action: Some(pb::fault_request::Action::List(true)) };
    let f = node::ask(s, &keys.fault(), Some(l.to_wire()), Duration::from_secs(10)).unwrap();
    (pb::ControlReply::from_wire(c.as_slice()).unwrap(), pb::FaultReply::from_wire(f.as_slice()).unwrap())
}

#[test]
fn hostile_service_calls_and_frames_neither_crash_the_bridge_nor_change_the_rig() {
    let panics = count_panics();
    let before_panics = panics.load(std::sync::atomic::Ordering::SeqCst);
    let n = net();
    let id = "fg-fuzz";
    // A rig waiting for its controller: its state holds still, so any change is the fuzz's.
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new(id, LoopMode::Free, cfg.tick_rate_hz);
    o.arm_timeout = Duration::from_secs(600);
    let h = service::start(p, cfg, &n.rig, o).unwrap();
    let b =
        Bridge::start(&n.peer, BridgeOptions { rig_id: id.into(), port: 0, ..Default::default() }).unwrap();
    let before = rig_state(&n.peer, id);

    let mut v = viewer(b.port());
    let ids: Vec<u32> = v.services.values().copied().collect();
    let mut fuzz = bridge_fuzz::Fuzz::new(0x5eed_f1a7);
    let (mut calls, mut answered_ok, mut other_encoding) = (0u64, 0u64, 0u64);
    for i in 0..10_000 {
        let service = if i % 2 == 0 { FAULT_SERVICE } else { CONTROL_SERVICE };
        let (encoding, payload) = fuzz.payload();
        // The SDK itself refuses an encoding the bridge did not declare, before the bridge sees
        // the call.
        other_encoding += u64::from(encoding != "json" && encoding != "protobuf");
        match call(&mut v, service, &encoding, &payload) {
            Ok(_) => answered_ok += 1,
            // A refusal says what was wrong.
            Err(e) => assert!(
                !e.is_empty(),
                "an empty refusal of {encoding} {:?}",
                String::from_utf8_lossy(&payload)
            ),
        }
        calls += 1;
    }
    // Every call was answered, and every one the bridge saw was counted; most were refused.
    let after_calls = b.report();
    let counted = |r: &BridgeReport| r.requests_forwarded + r.requests_refused;
    assert_eq!(counted(&after_calls) + other_encoding, calls, "{after_calls:?}");
    assert!(after_calls.requests_refused > calls / 2, "{after_calls:?}");

    // Malformed frames on connections of their own; the server may close one (counted) and is
    // connected to again.
    let (mut frames, mut closed) = (0u64, 0u64);
    let mut raw = bridge_fuzz::Raw::connect(b.port()).unwrap();
    for i in 0..2_000 {
        if raw.send_and_sometimes_drain(fuzz.frame(&ids), i, 50).is_err() {
            closed += 1;
            raw = bridge_fuzz::Raw::connect(b.port()).expect("the bridge still takes connections");
        }
        frames += 1;
    }
    eprintln!(
        "fuzz: {calls} calls ({answered_ok} answered ok, {other_encoding} in undeclared encodings), {frames} frames ({closed} connections closed)"
    );

    // Still serving: a valid request is answered, and a new viewer is taken.
    let (_, body) =
        call(&mut v, FAULT_SERVICE, "json", br#"{"list": true}"#).expect("a valid list after the fuzz");
    let list: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(list["error"], "", "{list}");
    let mut late = viewer(b.port());
    let (_, body) =
        call(&mut late, CONTROL_SERVICE, "json", br#"{"query": true}"#).expect("a query from a new viewer");
    let c: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(c["paused"], false, "{c}");

    // Some frames were well-formed calls (counted); none was counted twice.
    let r = b.report();
    assert!(
        counted(&r) >= counted(&after_calls) + 2 && counted(&r) <= counted(&after_calls) + frames + 2,
        "{r:?}"
    );
    // Nothing changed the rig: its state (digest, epoch, pause, set speed, tick) and its fault
    // table are what they were, and it saw exactly the read-only requests the bridge forwarded.
    let after = rig_state(&n.peer, id);
    assert_eq!(after, before, "the rig changed under the fuzz");
    assert!(after.1.faults.is_empty(), "{:?}", after.1.faults);
    drop((v, late));
    drop(b);
    h.stop();
    let rig = h.join().unwrap().report;
    assert_eq!(rig.run.status.armings, 0);
    assert_eq!(
        rig.fault_requests + rig.control_requests,
        r.requests_forwarded + 4,
        "the rig saw what the bridge forwarded and the 4 direct queries: {rig:?}"
    );
    assert_eq!(panics.load(std::sync::atomic::Ordering::SeqCst), before_panics, "something panicked");
}
