//! The shipped mutual-TLS configurations do what they say. A CA and the participants'
//! certificates are made here, the shipped `config/zenoh/mtls-*.json5` files are loaded and only
//! their certificate paths and endpoints changed, and a rig runs on them over QUIC as they do: a
//! participant without a certificate of the lab's CA, or on plain TCP, sees nothing; a certificate's common name is
//! its role (`controller` drives, `operator` reads, `injector` injects and controls), and a role
//! that may not do something is refused by the rig's access control, which the rig's own report
//! shows. Loopback only, multicast scouting off, every wait bounded.

use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::service::{self, ServiceHandle, ServiceOptions};
use flywheel_hil::transport::{node, pb};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose,
    SanType,
};
use zenoh::Wait;

fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/zenoh").join(name)
}

/// A certificate authority: its certificate and key.
struct Ca {
    cert: rcgen::Certificate,
    key: KeyPair,
}

impl Ca {
    fn new(name: &str) -> Ca {
        let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
        p.distinguished_name.push(DnType::CommonName, name);
        p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let key = KeyPair::generate().unwrap();
        Ca { cert: p.self_signed(&key).unwrap(), key }
    }

    /// Writes a leaf certificate with common name `cn` (valid for 127.0.0.1 and localhost)
    /// and its key into `dir` as `<file>.pem` and `<file>-key.pem`.
    fn issue(&self, dir: &Path, file: &str, cn: &str) {
        let mut p = CertificateParams::new(vec!["localhost".to_string()]).unwrap();
        p.subject_alt_names.push(SanType::IpAddress(IpAddr::V4(Ipv4Addr::LOCALHOST)));
        p.distinguished_name.push(DnType::CommonName, cn);
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages =
            vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        let key = KeyPair::generate().unwrap();
        let cert = p.signed_by(&key, &self.cert, &self.key).unwrap();
        std::fs::write(dir.join(format!("{file}.pem")), cert.pem()).unwrap();
        std::fs::write(dir.join(format!("{file}-key.pem")), key.serialize_pem()).unwrap();
    }
}

/// The lab's PKI for one test: the CA, the four roles' certificates, a certificate with an
/// unknown common name from the same CA, and a `controller` certificate from another CA.
struct Pki {
    dir: tempfile::TempDir,
    port: u16,
    /// zenoh's link: `quic`, the shipped configs' (mutual TLS 1.3 inside QUIC), or `tls`.
    proto: &'static str,
}

impl Pki {
    fn new() -> Pki {
        Pki::over("quic")
    }

    fn over(proto: &'static str) -> Pki {
        let dir = tempfile::tempdir().unwrap();
        let ca = Ca::new("flywheel lab CA");
        std::fs::write(dir.path().join("ca.pem"), ca.cert.pem()).unwrap();
        for role in ["rig", "controller", "operator", "injector", "stranger"] {
            ca.issue(dir.path(), role, role);
        }
        Ca::new("someone else's CA").issue(dir.path(), "forged-controller", "controller");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        Pki { dir, port, proto }
    }

    fn path(&self, file: &str) -> String {
        serde_json::to_string(&self.dir.path().join(file)).unwrap()
    }

    fn endpoint(&self) -> String {
        format!("[\"{}/127.0.0.1:{}\"]", self.proto, self.port)
    }

    /// The shipped `mtls-rig.json5` with this PKI's files and port.
    fn rig(&self) -> zenoh::Config {
        let mut c = zenoh::Config::from_file(shipped("mtls-rig.json5")).unwrap();
        let tls = "transport/link/tls";
        c.insert_json5(&format!("{tls}/root_ca_certificate"), &self.path("ca.pem")).unwrap();
        c.insert_json5(&format!("{tls}/listen_certificate"), &self.path("rig.pem")).unwrap();
        c.insert_json5(&format!("{tls}/listen_private_key"), &self.path("rig-key.pem")).unwrap();
        c.insert_json5("listen/endpoints", &self.endpoint()).unwrap();
        c
    }

    /// The shipped participant config of `role` (`mtls-<role>.json5`), presenting the
    /// certificate `cert` (`None`: none at all).
    fn participant(&self, role: &str, cert: Option<&str>) -> zenoh::Config {
        let mut c = zenoh::Config::from_file(shipped(&format!("mtls-{role}.json5"))).unwrap();
        let tls = "transport/link/tls";
        c.insert_json5(&format!("{tls}/root_ca_certificate"), &self.path("ca.pem")).unwrap();
        match cert {
            Some(f) => {
                c.insert_json5(&format!("{tls}/connect_certificate"), &self.path(&format!("{f}.pem")))
                    .unwrap();
                c.insert_json5(&format!("{tls}/connect_private_key"), &self.path(&format!("{f}-key.pem")))
                    .unwrap();
            }
            // Without mTLS on its side, zenoh's TLS client loads and sends no certificate.
            None => c.insert_json5(&format!("{tls}/enable_mtls"), "false").unwrap(),
        }
        c.insert_json5("connect/endpoints", &self.endpoint()).unwrap();
        c
    }

    fn open(&self, role: &str) -> zenoh::Session {
        node::open(self.participant(role, Some(role))).unwrap()
    }
}

/// A rig on the mTLS config, waiting for controller `reference`.
fn start_rig(pki: &Pki, rig_id: &str, mode: LoopMode, ticks: Option<u64>) -> (zenoh::Session, ServiceHandle) {
    let session = node::open(pki.rig()).unwrap();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new(rig_id, mode, cfg.tick_rate_hz);
    o.ticks = ticks;
    o.arm_timeout = Duration::from_secs(60);
    // Lockstep waits as long as it takes: five TLS rigs at once on a loaded 2-core machine.
    o.lockstep_timeout = Duration::from_secs(30);
    let h = service::start(p, cfg, &session, o).unwrap();
    (session, h)
}

fn reference_controller() -> ReferenceController {
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz)
}

/// The rig's description as `s` gets it, retried (a session takes a moment to find the rig)
/// for up to `wait`.
fn describe(s: &zenoh::Session, keys: &RigKeys, wait: Duration) -> Option<pb::RigDescription> {
    let bytes = node::ask(s, &keys.describe(), None, wait).ok()?;
    Some(pb::RigDescription::from_wire(bytes.as_slice()).unwrap())
}

/// How many messages arrive on `key` at `s` within `wait`.
fn count_messages(s: &zenoh::Session, key: &str, wait: Duration) -> usize {
    let sub = s.declare_subscriber(key).wait().unwrap();
    let end = Instant::now() + wait;
    let mut n = 0;
    while let Ok(Some(_)) = sub.recv_timeout(end.saturating_duration_since(Instant::now())) {
        n += 1;
        if Instant::now() >= end {
            break;
        }
    }
    n
}

fn fault_list() -> Vec<u8> {
    pb::FaultRequest { action: Some(pb::fault_request::Action::List(true)) }.to_wire()
}

fn control_query() -> Vec<u8> {
    pb::RigControl { action: Some(pb::rig_control::Action::Query(true)), ..Default::default() }.to_wire()
}

/// The reply's bytes to a query on `key`, retried for up to `wait`; `None` when nothing answers.
fn ask(s: &zenoh::Session, key: &str, payload: Vec<u8>, wait: Duration) -> Option<Vec<u8>> {
    node::ask(s, key, Some(payload), wait).ok()
}

#[test]
fn every_shipped_mtls_config_parses() {
    for f in ["mtls-rig.json5", "mtls-controller.json5", "mtls-operator.json5", "mtls-injector.json5"] {
        let c = zenoh::Config::from_file(shipped(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let endpoints =
            c.get_json(if f == "mtls-rig.json5" { "listen/endpoints" } else { "connect/endpoints" });
        assert!(endpoints.unwrap().contains("[\"quic/127.0.0.1:"), "{f}: a QUIC endpoint alone");
    }
}

#[test]
fn participants_without_the_labs_certificate_see_nothing() {
    let pki = Pki::new();
    let keys = RigKeys::new("mtls-strangers").unwrap();
    let (_rig, h) = start_rig(&pki, "mtls-strangers", LoopMode::Free, None);
    // The rig is there: an operator is answered and hears its samples.
    let operator = pki.open("operator");
    assert_eq!(
        describe(&operator, &keys, Duration::from_secs(10)).expect("the operator is answered").rig_id,
        "mtls-strangers"
    );
    assert!(
        count_messages(&operator, &keys.fast_sample(), Duration::from_secs(1)) > 0,
        "the operator hears samples"
    );

    let no_cert = node::open(pki.participant("operator", None)).unwrap();
    let forged = node::open(pki.participant("controller", Some("forged-controller"))).unwrap();
    let stranger = node::open(pki.participant("operator", Some("stranger"))).unwrap();
    let plain_tcp = {
        let ep = format!("tcp/127.0.0.1:{}", pki.port);
        node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap()
    };
    for (who, s) in [
        ("a TLS client without a certificate", &no_cert),
        ("a `controller` certificate of another CA", &forged),
        ("a certificate of the lab's CA with an unknown common name", &stranger),
        ("a plain TCP participant", &plain_tcp),
    ] {
        assert!(describe(s, &keys, Duration::from_secs(2)).is_none(), "{who} got the description");
        assert_eq!(
            count_messages(s, &keys.fast_sample(), Duration::from_millis(800)),
            0,
            "{who} heard samples"
        );
        assert_eq!(
            count_messages(s, &keys.status(), Duration::from_millis(500)),
            0,
            "{who} heard the status"
        );
        assert!(
            ask(s, &keys.fault(), fault_list(), Duration::from_secs(1)).is_none(),
            "{who}: fault answered"
        );
    }
    // The forged controller and the stranger answer the rig's samples as its controller would:
    // none of their commands arrives (they never hear a sample either, so they answer sample 0).
    let _forged =
        node::serve_controller(&forged, "mtls-strangers", "reference", reference_controller()).unwrap();
    let _stranger =
        node::serve_controller(&stranger, "mtls-strangers", "reference", reference_controller()).unwrap();
    std::thread::sleep(Duration::from_secs(1));
    h.stop();
    let r = h.join().unwrap().report;
    assert_eq!(r.run.status.armings, 0, "nobody armed the rig");
    assert_eq!((r.fault_requests, r.control_requests), (0, 0));
}

#[test]
fn an_operator_reads_but_its_commands_faults_and_controls_never_reach_the_rig() {
    let pki = Pki::new();
    let keys = RigKeys::new("mtls-operator").unwrap();
    let (_rig, h) = start_rig(&pki, "mtls-operator", LoopMode::Lockstep, None);
    let operator = pki.open("operator");
    let d = describe(&operator, &keys, Duration::from_secs(10)).expect("the operator gets the description");
    assert_eq!(d.rig_id, "mtls-operator");
    assert!(count_messages(&operator, &keys.fast_sample(), Duration::from_secs(1)) > 0, "samples");
    assert!(count_messages(&operator, &keys.status(), Duration::from_secs(1)) > 0, "status");
    // The operator runs the reference controller under the rig's controller id: with the
    // access control off it would arm the rig with its first answer.
    let ctl =
        node::serve_controller(&operator, "mtls-operator", "reference", reference_controller()).unwrap();
    // And it tries the keys it may not use, by name and by wildcard.
    for key in [keys.fault(), "flywheel/v1/mtls-operator/**".to_string(), "flywheel/v1/*/fault".into()] {
        assert!(
            ask(&operator, &key, fault_list(), Duration::from_secs(1)).is_none(),
            "fault query on {key} answered"
        );
    }
    for key in [keys.control(), "flywheel/v1/**".into()] {
        assert!(
            ask(&operator, &key, control_query(), Duration::from_secs(1)).is_none(),
            "control query on {key} answered"
        );
    }
    let wild = operator.declare_publisher("flywheel/v1/mtls-operator/**").wait().unwrap();
    wild.put(b"not even a command".to_vec()).wait().unwrap();
    std::thread::sleep(Duration::from_secs(1));
    drop(ctl);
    h.stop();
    let r = h.join().unwrap().report;
    assert_eq!(r.run.status.armings, 0, "the operator's commands armed the rig");
    assert_eq!(r.run.status.last_answered_tick, 0);
    assert_eq!(
        (r.foreign_commands, r.rejected_messages),
        (0, 0),
        "a command of the operator's reached the rig"
    );
    assert_eq!((r.fault_requests, r.control_requests), (0, 0), "a request of the operator's reached the rig");
}

#[test]
fn a_controller_certificate_arms_and_drives_the_rig() {
    let pki = Pki::new();
    let (_rig, h) = start_rig(&pki, "mtls-drive", LoopMode::Lockstep, Some(300));
    let controller = pki.open("controller");
    let operator = pki.open("operator");
    // The ground truth (1 kHz) goes to the operator, never to the controller under test.
    let key = RigKeys::new("mtls-drive").unwrap().truth();
    let truth_seen_by = |s: &zenoh::Session| s.declare_subscriber(key.as_str()).wait().unwrap();
    let (truth_c, truth_o) = (truth_seen_by(&controller), truth_seen_by(&operator));
    let _ctl =
        node::serve_controller(&controller, "mtls-drive", "reference", reference_controller()).unwrap();
    let out = h.join().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(truth_o.drain().count() > 0, "the operator gets the ground truth");
    assert_eq!(truth_c.drain().count(), 0, "the controller got the ground truth");
    assert!(out.physics_error.is_none(), "{:?}", out.physics_error);
    let r = out.report;
    eprintln!("{}", serde_json::to_string(&r).unwrap());
    assert_eq!(r.run.status.ticks, 300);
    assert_eq!(r.run.status.armings, 1);
    assert_eq!(r.run.status.late_commands, 0, "every tick ran on its controller's answer");
    assert_eq!(
        r.run.status.last_answered_tick + r.run.status.command_delay_ticks as u64,
        300,
        "answered up to the last due tick"
    );
    assert_eq!((r.foreign_commands, r.rejected_messages), (0, 0));
}

#[test]
fn only_the_injector_may_inject_faults_and_control_the_rig() {
    let pki = Pki::new();
    let keys = RigKeys::new("mtls-inject").unwrap();
    let (_rig, h) = start_rig(&pki, "mtls-inject", LoopMode::Free, None);
    let injector = pki.open("injector");
    let operator = pki.open("operator");
    let controller = pki.open("controller");
    let list = ask(&injector, &keys.fault(), fault_list(), Duration::from_secs(10))
        .expect("the injector is answered");
    assert!(pb::FaultReply::from_wire(list.as_slice()).unwrap().error.is_empty());
    let inject = pb::FaultRequest {
        action: Some(pb::fault_request::Action::Inject(pb::fault_request::Inject {
            spec: "side_load:top:x:10".into(),
            at_s: Some(100.0),
        })),
    };
    let reply =
        ask(&injector, &keys.fault(), inject.to_wire(), Duration::from_secs(5)).expect("inject answered");
    let reply = pb::FaultReply::from_wire(reply.as_slice()).unwrap();
    assert!(reply.error.is_empty() && reply.acknowledged_id != 0, "{reply:?}");
    let state =
        ask(&injector, &keys.control(), control_query(), Duration::from_secs(5)).expect("control answered");
    assert!(pb::ControlReply::from_wire(state.as_slice()).unwrap().error.is_empty());

    for (who, s) in [("operator", &operator), ("controller", &controller)] {
        // Both see the rig, so a refusal is the access control, not a missing link.
        assert!(describe(s, &keys, Duration::from_secs(10)).is_some(), "{who} sees the rig");
        assert!(
            ask(s, &keys.fault(), fault_list(), Duration::from_secs(1)).is_none(),
            "{who}'s fault list answered"
        );
        assert!(
            ask(s, &keys.fault(), inject.to_wire(), Duration::from_secs(1)).is_none(),
            "{who}'s inject answered"
        );
        assert!(
            ask(s, &keys.control(), control_query(), Duration::from_secs(1)).is_none(),
            "{who}'s control answered"
        );
    }
    h.stop();
    let r = h.join().unwrap().report;
    assert_eq!(r.fault_requests, 2, "the injector's list and inject, and nobody else's");
    assert_eq!(r.control_requests, 1, "the injector's query, and nobody else's");
}

/// The reproduction of why the shipped configs use `quic/` and not zenoh's `tls/` link: zenoh's TLS
/// link reads and writes one rustls connection from two threads at once (eclipse-zenoh/zenoh#2557;
/// rustls does not support it), so under load a link breaks (the controller's liveliness token is
/// withdrawn and comes back as the link is re-established: the rig pauses and arms again) or the
/// process aborts on corrupted memory, or a tick waits out the command timeout. With two busy
/// loops beside it, the drive test above failed 4 runs in 20 over `tls/` and 0 in 20 over `quic/`
/// (`docs/threat-model.md`).
#[test]
#[ignore = "reproduces a data race in zenoh's TLS link (upstream eclipse-zenoh/zenoh#2557): it fails \
about 1 run in 10 under CPU load and may abort the whole test process; the shipped configs use QUIC, \
which this suite tests; run by hand as docs/threat-model.md says"]
fn zenoh_tls_link_keeps_the_controller_token_under_load() {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;
    let pki = Pki::over("tls");
    let (rig, h) = start_rig(&pki, "tls-race", LoopMode::Lockstep, Some(300));
    let keys = RigKeys::new("tls-race").unwrap();
    let withdrawn = Arc::new(AtomicU64::new(0));
    let w = withdrawn.clone();
    let _seen = rig
        .liveliness()
        .declare_subscriber(keys.alive_controllers())
        .callback(move |s| {
            if s.kind() == zenoh::sample::SampleKind::Delete {
                w.fetch_add(1, Ordering::SeqCst);
            }
        })
        .wait()
        .unwrap();
    let controller = pki.open("controller");
    let operator = pki.open("operator");
    let truth = keys.truth();
    let _reads = operator.declare_subscriber(truth.as_str()).wait().unwrap();
    let _ctl = node::serve_controller(&controller, "tls-race", "reference", reference_controller()).unwrap();
    let r = h.join().unwrap().report;
    assert_eq!(withdrawn.load(Ordering::SeqCst), 0, "the controller's token was withdrawn while it ran");
    assert_eq!(r.run.status.armings, 1);
    assert_eq!(r.run.status.ticks, 300);
}
