//! The shipped zenoh configurations parse, and the access-controlled one does what it says: every
//! participant logs in, and its user is its role: only `controller` may put commands, only
//! `injector` may send fault and control requests, `operator` may read everything. Loopback
//! only, endpoints moved to a free port, every wait bounded.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use flywheel_hil::app::net::ZenohArgs;
use flywheel_hil::config;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::service::{self, ServiceHandle, ServiceOptions};
use flywheel_hil::transport::{node, pb};
use zenoh::Wait;

fn file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/zenoh").join(name)
}

#[test]
fn every_shipped_zenoh_config_parses() {
    for f in [
        "loopback.json5",
        "client.json5",
        "acl-rig.json5",
        "acl-controller.json5",
        "acl-operator.json5",
        "acl-injector.json5",
    ] {
        zenoh::Config::from_file(file(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let bad = ZenohArgs { zenoh_config: Some(file("no-such.json5")), ..Default::default() };
    let e = bad.open().expect_err("a missing file is an error").to_string();
    assert!(e.contains("no-such.json5"), "{e}");
}

/// The rig on `acl-rig.json5` at a free loopback port, and how its participants join it.
struct AclRig {
    ep: String,
    _session: zenoh::Session,
    handle: ServiceHandle,
    keys: RigKeys,
}

impl AclRig {
    fn start(rig_id: &str, mode: LoopMode, ticks: Option<u64>) -> AclRig {
        // The dictionary path in acl-rig.json5 is relative to the repository root, where cargo
        // runs the tests.
        std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).unwrap();
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let ep = format!("tcp/127.0.0.1:{port}");
        let rig = ZenohArgs {
            zenoh_config: Some(file("acl-rig.json5")),
            listen: vec![ep.clone()],
            ..Default::default()
        };
        let session = rig.open().unwrap();
        let (p, cfg) = config::load_rig(None, &[]).unwrap();
        let p = config::with_case(&p, "I-3", &[]).unwrap();
        let mut o = ServiceOptions::new(rig_id, mode, cfg.tick_rate_hz);
        o.ticks = ticks;
        o.arm_timeout = Duration::from_secs(60);
        let handle = service::start(p, cfg, &session, o).unwrap();
        AclRig { ep, _session: session, handle, keys: RigKeys::new(rig_id).unwrap() }
    }

    /// A participant joining with `acl-<role>.json5`.
    fn join(&self, role: &str) -> zenoh::Session {
        let f = file(&format!("acl-{role}.json5"));
        ZenohArgs { zenoh_config: Some(f), connect: vec![self.ep.clone()], ..Default::default() }
            .open()
            .unwrap()
    }
}

fn reference_controller() -> ReferenceController {
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz)
}

fn fault_list() -> Vec<u8> {
    pb::FaultRequest { action: Some(pb::fault_request::Action::List(true)) }.to_wire()
}

fn control_query() -> Vec<u8> {
    pb::RigControl { action: Some(pb::rig_control::Action::Query(true)), ..Default::default() }.to_wire()
}

/// The reply's bytes to a query on `key`, retried for up to `wait`; `None` when nothing answers.
fn ask(s: &zenoh::Session, key: &str, payload: Option<Vec<u8>>, wait: Duration) -> Option<Vec<u8>> {
    node::ask(s, key, payload, wait).ok()
}

#[test]
fn only_the_authenticated_injector_may_inject_faults_and_control_the_rig() {
    let rig = AclRig::start("acl-rig", LoopMode::Free, None);
    let keys = &rig.keys;
    let injector = rig.join("injector");
    let operator = rig.join("operator");
    let controller = rig.join("controller");
    assert!(
        ask(&injector, &keys.fault(), Some(fault_list()), Duration::from_secs(10)).is_some(),
        "the injector is answered"
    );
    assert!(ask(&injector, &keys.control(), Some(control_query()), Duration::from_secs(5)).is_some());
    for (who, s) in [("operator", &operator), ("controller", &controller)] {
        // Both may do everything else: the description answers them.
        let d = ask(s, &keys.describe(), None, Duration::from_secs(10))
            .unwrap_or_else(|| panic!("{who}: no description"));
        assert_eq!(pb::RigDescription::from_wire(d.as_slice()).unwrap().rig_id, "acl-rig");
        // A wildcard reaches the fault queryable too unless the rules allow by inclusion.
        for key in [keys.fault(), "flywheel/v1/acl-rig/**".into(), "flywheel/v1/*/fault".into()] {
            assert!(
                ask(s, &key, Some(fault_list()), Duration::from_secs(1)).is_none(),
                "{who}'s fault query on {key} answered"
            );
        }
        assert!(
            ask(s, &keys.control(), Some(control_query()), Duration::from_secs(1)).is_none(),
            "{who}'s control query answered"
        );
    }
    // A participant that does not log in gets nothing, not even the description.
    let anonymous = node::open(node::loopback_config(&[], std::slice::from_ref(&rig.ep)).unwrap()).unwrap();
    assert!(
        ask(&anonymous, &keys.describe(), None, Duration::from_secs(2)).is_none(),
        "answered without a login"
    );
    assert!(ask(&anonymous, &keys.fault(), Some(fault_list()), Duration::from_secs(1)).is_none());
    rig.handle.stop();
    let out = rig.handle.join().unwrap();
    assert_eq!(out.report.fault_requests, 1, "only the injector's request reached the rig");
    assert_eq!(out.report.control_requests, 1, "only the injector's request reached the rig");
}

#[test]
fn only_the_controller_user_drives_the_rig() {
    let rig = AclRig::start("acl-drive", LoopMode::Lockstep, Some(200));
    let keys = &rig.keys;
    let operator = rig.join("operator");
    let status = operator.declare_subscriber(keys.status()).wait().unwrap();
    // The operator answers the rig's samples under the rig's controller id, by the command key
    // and by a wildcard: with the access control off the rig would arm on its first answer.
    let as_operator =
        node::serve_controller(&operator, "acl-drive", "reference", reference_controller()).unwrap();
    let wild = operator.declare_publisher("flywheel/v1/acl-drive/**").wait().unwrap();
    wild.put(b"not a command".to_vec()).wait().unwrap();
    let end = Instant::now() + Duration::from_secs(2);
    let mut last = None;
    while let Ok(Some(s)) = status.recv_timeout(end.saturating_duration_since(Instant::now())) {
        // The operator's own wildcard put reaches its own subscriber: not a status.
        if let Ok(m) = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()) {
            last = Some(m);
        }
    }
    let last = last.expect("the operator hears the rig's status");
    assert!(!last.armed, "the operator's commands armed the rig");
    assert_eq!(last.header.unwrap_or_default().tick, 0);
    drop(as_operator);

    let controller = rig.join("controller");
    let _ctl = node::serve_controller(&controller, "acl-drive", "reference", reference_controller()).unwrap();
    let r = rig.handle.join().unwrap().report;
    assert_eq!(
        (r.run.status.ticks, r.run.status.armings, r.run.status.late_commands),
        (200, 1, 0),
        "the controller drove every tick"
    );
    assert_eq!((r.foreign_commands, r.rejected_messages), (0, 0), "the operator's put reached the rig");
}
