//! The shipped zenoh configurations parse, and the access-controlled one does what it says: only
//! the authenticated injector may send fault requests; an operator may do everything else.
//! Loopback only, endpoints moved to a free port, every wait bounded.

use std::path::PathBuf;
use std::time::Duration;

use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::pb;
use flywheel_hil::transport::service::{self, ServiceOptions};
use zenoh::Wait;

fn file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/zenoh").join(name)
}

#[test]
fn every_shipped_zenoh_config_parses() {
    for f in ["loopback.json5", "client.json5", "acl-rig.json5", "acl-operator.json5", "acl-injector.json5"] {
        zenoh::Config::from_file(file(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let bad = ZenohArgs { zenoh_config: Some(file("no-such.json5")), ..Default::default() };
    let e = bad.open().expect_err("a missing file is an error").to_string();
    assert!(e.contains("no-such.json5"), "{e}");
}

/// The first reply to a fault-list query, or None when nothing answers within 2 s.
fn list_faults(s: &zenoh::Session, key: &str) -> Option<pb::FaultReply> {
    let req = pb::FaultRequest { action: Some(pb::fault_request::Action::List(true)) };
    let r = s.get(key).payload(req.to_wire()).timeout(Duration::from_secs(2)).wait().unwrap();
    let reply = r.recv().ok()?;
    Some(pb::FaultReply::from_wire(reply.result().ok()?.payload().to_bytes().as_ref()).unwrap())
}

#[test]
fn only_the_authenticated_injector_may_inject_faults() {
    // The dictionary path in acl-rig.json5 is relative to the repository root, where cargo runs
    // the tests.
    std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let args = |f: &str, listen: bool| ZenohArgs {
        zenoh_config: Some(file(f)),
        listen: if listen { vec![ep.clone()] } else { vec![] },
        connect: if listen { vec![] } else { vec![ep.clone()] },
        client: false,
    };
    let rig_session = args("acl-rig.json5", true).open().unwrap();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new("acl-rig", LoopMode::Free, cfg.tick_rate_hz);
    o.ticks = None;
    let h = service::start(p, cfg, &rig_session, o).unwrap();
    let keys = RigKeys::new("acl-rig").unwrap();

    let injector = args("acl-injector.json5", false).open().unwrap();
    let operator = args("acl-operator.json5", false).open().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    assert!(list_faults(&injector, &keys.fault()).is_some(), "the injector is answered");
    assert!(list_faults(&operator, &keys.fault()).is_none(), "the operator's fault query is refused");
    // The operator may do everything else: the description answers it.
    let r = operator.get(keys.describe()).timeout(Duration::from_secs(5)).wait().unwrap();
    let d = pb::RigDescription::from_wire(r.recv().unwrap().result().unwrap().payload().to_bytes().as_ref())
        .unwrap();
    assert_eq!(d.rig_id, "acl-rig");
    h.stop();
    let out = h.join().unwrap();
    assert_eq!(out.report.fault_requests, 1, "only the injector's request reached the rig");
}
