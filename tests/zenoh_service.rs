//! The rig service and the reference controller as zenoh participants in one process (separate
//! sessions on loopback, multicast scouting off): lockstep levitation and reproducibility, real
//! time at a rate this machine keeps, malformed and hostile messages, fault injection, rig
//! control and the description. Every wait is bounded; nothing asserts wall-clock timing.

use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::controller::{Command as Cmd, ReferenceController};
use flywheel_hil::rig::{LoopMode, Rig};
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::keys::RigKeys;
use flywheel_hil::transport::service::{self, ServiceHandle, ServiceOptions, ServiceOutput};
use flywheel_hil::transport::{codec, node, pb};
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

struct Net {
    rig: zenoh::Session,
    peer: zenoh::Session,
}

fn net() -> Net {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    Net { rig, peer }
}

fn start(n: &Net, id: &str, mode: LoopMode, ticks: Option<u64>, set: &[&str]) -> ServiceHandle {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let (p, cfg) = config::load_rig(None, &set).unwrap();
    let p = config::with_case(&p, "I-3", &set).unwrap();
    let mut o = ServiceOptions::new(id, mode, cfg.tick_rate_hz);
    o.ticks = ticks;
    o.lockstep_timeout = Duration::from_secs(2);
    o.arm_timeout = Duration::from_secs(10);
    service::start(p, cfg, &n.rig, o).unwrap()
}

fn controller(n: &Net, id: &str, set: &[&str]) -> node::ControllerGuard {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let (_, cfg) = config::load_rig(None, &set).unwrap();
    node::serve_controller(
        &n.peer,
        id,
        "reference",
        ReferenceController::new(cfg.controller, cfg.tick_rate_hz),
    )
    .unwrap()
}

/// Sends a query and decodes the reply.
fn ask<M: Wire>(s: &zenoh::Session, key: &str, payload: Vec<u8>) -> M {
    let r = s.get(key).payload(payload).timeout(Duration::from_secs(10)).wait().unwrap();
    let reply = r.recv().expect("a reply within 10 s");
    M::from_wire(reply.result().expect("an ok reply").payload().to_bytes().as_ref()).unwrap()
}

/// The newest status, waiting until `pred` holds (bounded).
/// (A ring: a status watcher that stops reading must never hold up zenoh, as a full FIFO would.)
fn status_until(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>,
    what: &str,
    pred: impl Fn(&pb::RigStatus) -> bool,
) -> pb::RigStatus {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        if let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(200)) {
            let m = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()).unwrap();
            if pred(&m) {
                return m;
            }
        }
    }
    panic!("status never showed {what} within 30 s");
}

fn lockstep_run(ticks: u64) -> ServiceOutput {
    let n = net();
    let _c = controller(&n, "loop-rig", &[]);
    start(&n, "loop-rig", LoopMode::Lockstep, Some(ticks), &[]).join().unwrap()
}

#[test]
fn reference_controller_levitates_the_rig_through_zenoh_in_lockstep() {
    let out = lockstep_run(3000);
    let r = &out.report;
    eprintln!("{}", serde_json::to_string(r).unwrap());
    assert_eq!(r.run.status.ticks, 3000);
    assert_eq!(r.missed_commands, 0, "every tick answered");
    let d = r.run.status.command_delay_ticks as u64;
    assert_eq!(r.run.status.last_answered_tick, 3000 - d, "the answer to sample k drives tick k + d");
    assert!(r.run.round_trip.count > 3000 - d, "a round trip per answer");
    assert!(r.first_contact_s.is_none(), "levitated through the network");
    let o = r.levitated_max_orbit_um;
    // ≈ 46 µm: the flywheel's unbalance through its hub; the catcher clearance is 254 µm.
    assert!(o.top < 75.0 && o.bottom < 75.0, "{o:?}");
}

#[test]
fn lockstep_through_zenoh_is_bit_reproducible_and_equals_the_in_process_run() {
    let a = lockstep_run(500).rig;
    let b = lockstep_run(500).rig;
    let same = |x: &Rig, y: &Rig| {
        x.integrator.y.iter().zip(&y.integrator.y).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    assert!(same(&a, &b));
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut c = Rig::new(p, cfg.clone()).unwrap();
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let clock = flywheel_hil::rig::clock::MockClock::new();
    flywheel_hil::rig::run_loop(&mut c, &mut ctl, &clock, LoopMode::Lockstep, 500, |_| {}).unwrap();
    assert!(same(&a, &c), "the network changes nothing");
}

#[test]
fn real_time_mode_arms_paces_ticks_and_accounts_for_every_due_command() {
    // What real time does, independent of this machine's timing: the loop arms on the
    // controller's first answer, the ticks are paced (never faster than the wall clock), every due
    // command is on time, waited for or late, and every overrun is attributed to the rig or the
    // machine. Whether the run stays valid depends on this machine's round trip; the demo and the
    // benchmark measure that, a test must not depend on it.
    let n = net();
    let _c = controller(&n, "rt-rig", &[]);
    let h = start(&n, "rt-rig", LoopMode::Realtime, Some(2000), &["rig.overload.on_invalid=\"continue\""]);
    let out = h.join().unwrap();
    let r = &out.report;
    eprintln!("{}", serde_json::to_string(r).unwrap());
    assert_eq!((r.run.status.mode.as_str(), r.run.status.ticks, r.run.status.armings), ("realtime", 2000, 1));
    assert!(r.wall_time_s >= 2000.0 / 10_000.0 * 0.999, "paced: {} s for 0.2 s simulated", r.wall_time_s);
    let d = r.run.status.command_delay_ticks as u64;
    assert_eq!(r.run.status.commands_due, 2000 - (d - 1), "a command due at every tick from tick d on");
    assert_eq!(
        r.run.status.commands_on_time + r.run.status.commands_waited + r.run.status.late_commands,
        r.run.status.commands_due
    );
    assert!(
        r.run.round_trip.count >= r.run.status.commands_on_time + r.run.status.commands_waited,
        "each applied answer was timed"
    );
    assert_eq!(
        r.run.status.overruns,
        r.run.status.overruns_rig + r.run.status.overruns_machine,
        "every overrun attributed"
    );
    assert_eq!(r.run.tet_wall.count, 2000);
    assert!(matches!(out.events.first(), Some(flywheel_hil::rig::RigEvent::Armed { tick: 0, .. })));
}

#[test]
fn a_rig_whose_controller_never_answers_fails_to_arm_naming_it() {
    let n = net();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new("lonely", LoopMode::Realtime, cfg.tick_rate_hz);
    o.ticks = Some(100);
    o.controller_id = "mine".into();
    o.arm_timeout = Duration::from_millis(500);
    // A controller is there, but under another id: it does not count.
    let _c = controller(&n, "lonely", &[]);
    let e = match service::start(p, cfg, &n.rig, o).unwrap().join() {
        Err(e) => e.to_string(),
        Ok(out) => panic!("armed without its controller: {:?}", out.report),
    };
    assert!(e.contains("`mine`") && e.contains("flywheel/v1/lonely/command"), "{e}");
    assert!(e.contains("sample 0"), "{e}");
}

/// The rig's events as they come, queued.
fn event_queue(
    n: &Net,
    keys: &RigKeys,
) -> zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>> {
    n.peer.declare_subscriber(keys.event()).with(zenoh::handlers::FifoChannel::new(10_000)).wait().unwrap()
}

/// The details of the queued events of `kind`, in order.
fn events_of(
    q: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    kind: &str,
) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    while let Ok(Some(s)) = q.try_recv() {
        let e = pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()).unwrap();
        if e.kind == kind {
            out.push(serde_json::from_str(&e.detail_json).unwrap());
        }
    }
    out
}

/// Why the rig refuses a message on its command key, judged the way the rig's command callback
/// judges it (the live rig's answer: the sample it last published is ≥ 1 and the epoch is 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Refusal {
    Malformed,
    Foreign,
    Stale,
    Unpublished,
    /// Would be taken: the generator must never make one.
    Taken,
}

fn refusal(bytes: &[u8], limit_a: f64, published: u64) -> Refusal {
    match codec::decode_command_from(bytes, limit_a) {
        Err(_) => Refusal::Malformed,
        Ok(d) if d.controller_id != "reference" => Refusal::Foreign,
        Ok(d) if d.epoch != 0 => Refusal::Stale,
        Ok(d) if d.tick > published => Refusal::Unpublished,
        Ok(_) => Refusal::Taken,
    }
}

/// A lockstep run flooded from outside while it levitates: garbage, messages of another type,
/// commands with absurd fields (NaN, ±1e300, 0–9 currents, 300-character ids, random ticks and
/// epochs), bit-flipped copies of a valid command under a second id, a forged future tick and a
/// stale epoch under the real controller's id, and a flood from another controller. None of it
/// reaches the magnets: the run ends bit for bit where the undisturbed run ends, every message is
/// counted under its reason (exactly), foreign ones by sender, and each new sender is announced.
#[test]
fn hostile_commands_change_no_bit_of_a_lockstep_run_and_are_counted_by_reason_and_sender() {
    use rand::{Rng, SeedableRng};
    const TICKS: u64 = 3000;
    let undisturbed = lockstep_run(TICKS).rig.state_digest();

    let n = net();
    let keys = RigKeys::new("bad-rig").unwrap();
    let status =
        n.peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let events = event_queue(&n, &keys);
    let _c = controller(&n, "bad-rig", &[]);
    let h = start(&n, "bad-rig", LoopMode::Lockstep, Some(TICKS), &[]);
    status_until(&status, "a running loop", |m| m.header.as_ref().is_some_and(|h| h.tick >= 500));
    // Paused while the flood lands, so that it is all counted before the run ends; in lockstep a
    // pause changes nothing of the trajectory.
    let paused: pb::ControlReply = ask(
        &n.peer,
        &keys.control(),
        pb::RigControl { action: Some(pb::rig_control::Action::Pause(true)), ..Default::default() }.to_wire(),
    );
    assert!(paused.error.is_empty() && paused.tick >= 500 && paused.tick < TICKS, "{paused:?}");

    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    let limit = cfg.amb.radial.max_coil_current_a.max(cfg.amb.axial.max_coil_current_a);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let good = Cmd { control_current_a: [0.1, 0.0, 0.0, 0.0, -1.0] };
    let mut flood: Vec<Vec<u8>> = Vec::new();
    for _ in 0..2000 {
        let len = rng.gen_range(0..64);
        flood.push((0..len).map(|_| rng.gen()).collect()); // random bytes
    }
    let obs = flywheel_hil::rig::controller::Observation::default();
    flood.push(codec::fast_sample("x", 0, &obs, false).to_wire()); // a FastSample, not a Command
    let absurd = [f64::NAN, f64::INFINITY, 1e300, -1e300, 0.0, 1e-300, 7.0];
    for i in 0..2000 {
        let n_currents = rng.gen_range(0..10);
        let m = pb::Command {
            controller_id: if i % 3 == 0 { "x".repeat(300) } else { format!("absurd-{}", i % 40) },
            answers_tick: rng.gen(),
            control_current_a: (0..n_currents).map(|_| absurd[rng.gen_range(0..absurd.len())]).collect(),
            epoch: rng.gen_range(0..3),
        };
        flood.push(m.to_wire());
    }
    // Bit-flipped copies of a valid command answering the tick the rig is on, under a second id.
    let valid = codec::command("intruder", paused.tick, &good).to_wire();
    for _ in 0..2000 {
        let mut b = valid.clone();
        let bit = rng.gen_range(0..8 * b.len());
        b[bit / 8] ^= 1 << (bit % 8);
        flood.push(b);
    }
    // Under the real controller's id: a tick never published, and a stale epoch.
    flood.push(codec::command("reference", u64::MAX / 2, &good).to_wire());
    for _ in 0..100 {
        let mut m = codec::command("reference", 1, &good);
        m.epoch = 7;
        flood.push(m.to_wire());
    }
    // A flood from another controller, far above the tick rate.
    for _ in 0..5000 {
        flood.push(codec::command("evil", 1, &good).to_wire());
    }
    let mut want = std::collections::BTreeMap::<Refusal, u64>::new();
    let mut want_by_id = std::collections::BTreeMap::<String, u64>::new();
    for b in &flood {
        let r = refusal(b, limit, paused.tick);
        *want.entry(r).or_default() += 1;
        if r == Refusal::Foreign {
            *want_by_id.entry(codec::decode_command_from(b, limit).unwrap().controller_id).or_default() += 1;
        }
    }
    assert!(!want.contains_key(&Refusal::Taken), "the generator made an acceptable command: {want:?}");
    for b in &flood {
        n.peer
            .put(keys.command(), b.clone())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
    }
    let count = |r| want.get(&r).copied().unwrap_or(0);
    let counted = status_until(&status, "every bad message counted", |m| {
        m.rejected_messages >= count(Refusal::Malformed)
            && m.stale_commands >= count(Refusal::Stale)
            && m.foreign_commands >= count(Refusal::Foreign)
    });
    let resumed: pb::ControlReply = ask(
        &n.peer,
        &keys.control(),
        pb::RigControl { action: Some(pb::rig_control::Action::Resume(true)), ..Default::default() }
            .to_wire(),
    );
    assert_eq!(resumed.tick, paused.tick, "nothing ran while paused");
    let out = h.join().unwrap();
    let r = &out.report;
    eprintln!("expected {want:?}; report {}", serde_json::to_string(r).unwrap());
    assert_eq!(r.run.status.ticks, TICKS);
    assert_eq!(out.rig.state_digest(), undisturbed, "the flood changed the trajectory");
    assert_eq!(r.rejected_messages, count(Refusal::Malformed), "malformed, each counted once");
    assert_eq!(r.run.status.stale_commands, count(Refusal::Stale), "stale epochs");
    assert_eq!(r.run.status.unpublished_commands, count(Refusal::Unpublished), "ticks never published");
    assert_eq!(r.foreign_commands, count(Refusal::Foreign), "other controllers'");
    assert_eq!(r.rejected_commands, 0, "none reached the rig");
    assert_eq!(r.missed_commands, 0, "the real controller was never crowded out");
    assert!(r.first_contact_s.is_none(), "the rotor never noticed");
    // By sender: the first MAX_FOREIGN_IDS ids by name, the rest together.
    assert_eq!(r.foreign_commands_by_id.values().sum::<u64>(), r.foreign_commands);
    assert_eq!(
        r.foreign_commands_by_id.len(),
        service::MAX_FOREIGN_IDS + 1,
        "{:?}",
        r.foreign_commands_by_id.keys()
    );
    assert!(r.foreign_commands_by_id.contains_key(service::OTHER_IDS));
    for (id, &k) in &r.foreign_commands_by_id {
        if id != service::OTHER_IDS {
            assert_eq!(k, want_by_id[id.as_str()], "{id}");
        }
    }
    // Each sender told apart was announced once, with the id the rig drives from.
    let mut announced = Vec::new();
    for v in events_of(&events, "foreign_controller") {
        assert_eq!(v["driving_controller_id"], "reference");
        announced.push(v["controller_id"].as_str().unwrap().to_string());
    }
    let mut told: Vec<String> =
        r.foreign_commands_by_id.keys().filter(|k| *k != service::OTHER_IDS).cloned().collect();
    announced.sort();
    told.sort();
    assert_eq!(announced, told);
    assert!(counted.foreign_controller_seen && counted.controller_id == "reference", "{counted:?}");
}

/// A takeover is an explicit request, never a race: with two controllers answering, the rig drives
/// from the one it armed with and refuses the other's commands as foreign; a `take_over` request
/// (a malformed id refused first) hands the magnets to the second, announced by an event; the first
/// may then go. Both compute the same law on the same samples, so the run ends bit for bit where a
/// run driven by one controller throughout ends.
#[test]
fn a_takeover_request_hands_the_magnets_to_another_controller_and_the_run_goes_on() {
    use pb::rig_control::Action;
    const TICKS: u64 = 3000;
    let undisturbed = lockstep_run(TICKS).rig.state_digest();
    let n = net();
    let keys = RigKeys::new("takeover-rig").unwrap();
    let status =
        n.peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let events = event_queue(&n, &keys);
    let first = controller(&n, "takeover-rig", &[]);
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    let _second = node::serve_controller(
        &n.peer,
        "takeover-rig",
        "backup",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )
    .unwrap();
    let h = start(&n, "takeover-rig", LoopMode::Lockstep, Some(TICKS), &[]);
    let before = status_until(&status, "the backup refused while the first drives", |m| {
        m.header.as_ref().is_some_and(|h| h.tick >= 1000) && m.foreign_commands > 0
    });
    assert_eq!(before.controller_id, "reference");
    let control = |a: Action| -> pb::ControlReply {
        ask(&n.peer, &keys.control(), pb::RigControl { action: Some(a), ..Default::default() }.to_wire())
    };
    let bad = control(Action::TakeOver("no/such id".into()));
    assert!(bad.error.starts_with("take_over:") && bad.controller_id == "reference", "{bad:?}");
    let took = control(Action::TakeOver("backup".into()));
    assert!(took.error.is_empty() && took.controller_id == "backup", "{took:?}");
    assert!(took.tick >= 1000 && took.tick < TICKS, "{took:?}");
    drop(first);
    let out = h.join().unwrap();
    let r = &out.report;
    assert_eq!(r.run.status.ticks, TICKS);
    assert!(r.first_contact_s.is_none(), "levitated through the takeover");
    assert_eq!(out.rig.state_digest(), undisturbed, "the takeover changed the trajectory");
    assert!(r.foreign_commands_by_id["backup"] > 0, "{:?}", r.foreign_commands_by_id);
    let takeovers: Vec<(String, String)> = events_of(&events, "controller_takeover")
        .iter()
        .map(|v| (v["from"].as_str().unwrap().into(), v["to"].as_str().unwrap().into()))
        .collect();
    assert_eq!(takeovers, [("reference".to_string(), "backup".to_string())]);
}

#[test]
fn faults_are_acknowledged_activated_and_shown_in_truth_and_control_requests_act() {
    let n = net();
    let keys = RigKeys::new("f-rig").unwrap();
    let truth = n
        .peer
        .declare_subscriber(keys.truth())
        .with(zenoh::handlers::FifoChannel::new(100_000))
        .wait()
        .unwrap();
    let status =
        n.peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let _c = controller(&n, "f-rig", &[]);
    let h = start(&n, "f-rig", LoopMode::Lockstep, None, &[]);
    status_until(&status, "a running loop", |m| m.header.as_ref().is_some_and(|h| h.tick >= 100));

    // The description: decodable, with the signal list and the contract.
    let d: pb::RigDescription = ask(&n.peer, &keys.describe(), Vec::new());
    assert_eq!((d.rig_id.as_str(), d.tick_rate_hz, d.signals.len()), ("f-rig", 10_000.0, 19));
    assert!(d.config_toml.contains("[rig.controller]"), "the configuration in force");
    assert_eq!(d.file_descriptor_set, flywheel_hil::transport::FILE_DESCRIPTOR_SET);
    let probe = d.signals.iter().find(|s| s.name == "probe.top_x").unwrap();
    assert_eq!((probe.unit.as_str(), probe.sensitivity), ("V", 7870.0));

    use pb::fault_request::{Action, Inject};
    let fault = |a: Action| -> pb::FaultReply {
        ask(&n.peer, &keys.fault(), pb::FaultRequest { action: Some(a) }.to_wire())
    };
    // A bad spec is refused with a reason; a good one is acknowledged with its id.
    let bad = fault(Action::Inject(Inject { spec: "mb:sideways:power_loss".into(), at_s: None }));
    assert!(bad.error.contains("sideways") && bad.acknowledged_id == 0, "{}", bad.error);
    let ok = fault(Action::Inject(Inject { spec: "side_load:top:x:200".into(), at_s: Some(0.05) }));
    assert!(ok.error.is_empty(), "{}", ok.error);
    let id = ok.acknowledged_id;
    assert!(id >= 1);
    assert!(ok.faults.iter().any(|f| f.id == id && (f.state == "scheduled" || f.state == "active")));
    // It shows in the truth once active.
    let start_t = Instant::now();
    let mut seen = false;
    while !seen && start_t.elapsed() < Duration::from_secs(30) {
        if let Ok(Some(s)) = truth.recv_timeout(Duration::from_millis(200)) {
            let g = pb::GroundTruth::from_wire(s.payload().to_bytes().as_ref()).unwrap();
            let t = g.header.unwrap().sim_time_s;
            if g.active_fault_ids.contains(&id) {
                assert!(t >= 0.05 - 1e-9, "active only from its time: {t}");
                seen = true;
            }
        }
    }
    assert!(seen, "the fault shows in the ground truth");
    let cleared = fault(Action::Clear(id));
    assert!(cleared.faults.iter().any(|f| f.id == id && f.state == "cleared"), "{cleared:?}");
    assert!(!fault(Action::Clear(999)).error.is_empty(), "an unknown id is refused");
    // An excitation travels as its spec, is listed with its JSON, and one at the tick rate's
    // Nyquist frequency is refused naming it.
    let spec = "excite:top_x:250:5e-6";
    let ex = fault(Action::Inject(Inject { spec: spec.into(), at_s: None }));
    assert!(ex.error.is_empty(), "{}", ex.error);
    let listed = ex.faults.iter().find(|f| f.id == ex.acknowledged_id).expect("listed");
    let back: flywheel_hil::rig::faults::Fault = serde_json::from_str(&listed.fault_json).unwrap();
    assert_eq!(back, flywheel_hil::rig::faults::parse_fault(spec).unwrap().0, "{}", listed.fault_json);
    let high = fault(Action::Inject(Inject { spec: "excite:top_x:5000:5e-6".into(), at_s: None }));
    assert!(high.error.contains("Nyquist frequency 5000 Hz") && high.acknowledged_id == 0, "{}", high.error);
    assert!(fault(Action::Clear(ex.acknowledged_id)).error.is_empty());

    // Rig control: pause stops the ticks, resume restarts them, a bad speed is refused.
    use pb::rig_control::Action as C;
    let control = |a: C| -> pb::ControlReply {
        ask(&n.peer, &keys.control(), pb::RigControl { action: Some(a), ..Default::default() }.to_wire())
    };
    let p = control(C::Pause(true));
    assert!(p.paused && p.error.is_empty());
    std::thread::sleep(Duration::from_millis(300));
    let t1 = control(C::Query(true)).tick;
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(control(C::Query(true)).tick, t1, "paused: no ticks");
    assert!(!control(C::Resume(true)).paused);
    assert!(control(C::SetSpeedRevPerMin(f64::NAN)).error.contains("set_speed"));
    assert!(control(C::SetSpeedRevPerMin(1e6)).error.contains("set_speed"));
    assert_eq!(control(C::SetSpeedRevPerMin(30_000.0)).set_speed_rev_per_min, 30_000.0);
    status_until(&status, "ticks after resume", |m| m.header.as_ref().is_some_and(|h| h.tick > t1 + 200));
    h.stop();
    let out = h.join().unwrap();
    assert!(out
        .events
        .iter()
        .any(|e| matches!(e, flywheel_hil::rig::RigEvent::FaultActivated { id: i, .. } if *i == id)));
    assert_eq!(
        out.report.rejected_messages, 5,
        "the bad spec, the unknown id, the excitation above Nyquist and two bad speeds: {:?}",
        out.report
    );
}

#[test]
fn a_split_recording_moves_on_by_size_and_every_part_opens_alone() {
    let n = net();
    let dir = tempfile::tempdir().unwrap();
    const PART: u64 = 200_000;
    let split = flywheel_hil::record::Split { max_bytes: Some(PART), max_seconds: None };
    let rec =
        flywheel_hil::record::Recorder::start_split(&n.peer, "rec-rig", &dir.path().join("soak.mcap"), split)
            .unwrap();
    let _c = controller(&n, "rec-rig", &[]);
    std::thread::sleep(Duration::from_millis(300));
    start(&n, "rec-rig", LoopMode::Lockstep, Some(2000), &[]).join().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let stats = rec.finish().unwrap();
    assert!(stats.files.len() >= 2, "{:?}", stats.files);
    assert_eq!(stats.files[0], dir.path().join("soak-0000.mcap"));
    let mut fast_rows = 0;
    for (i, f) in stats.files.iter().enumerate() {
        let size = std::fs::metadata(f).unwrap().len();
        // At most one message, the summary's index records and a schema beyond the limit.
        let slack = 2 * flywheel_hil::transport::FILE_DESCRIPTOR_SET.len() as u64 + 20_000;
        assert!(size < PART + slack, "part {i} is {size} bytes");
        let out = flywheel_hil::record::mcap_to_csv(f, &dir.path().join(format!("csv{i}"))).unwrap();
        fast_rows += out.iter().filter(|(p, _)| p.ends_with("sample_fast.csv")).map(|(_, n)| n).sum::<u64>();
    }
    assert_eq!(fast_rows, stats.messages["/flywheel/sample/fast"], "no message lost between parts");
    assert!(fast_rows >= 2000, "every lockstep tick recorded: {fast_rows}");
}

#[test]
fn a_recording_stops_while_the_rig_runs_on() {
    let n = net();
    let dir = tempfile::tempdir().unwrap();
    let rec =
        flywheel_hil::record::Recorder::start(&n.peer, "live-rig", &dir.path().join("live.mcap")).unwrap();
    let _c = controller(&n, "live-rig", &[]);
    // Lockstep with no end: the stream never pauses.
    let h = start(&n, "live-rig", LoopMode::Lockstep, None, &[]);
    std::thread::sleep(Duration::from_millis(800));
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(rec.finish()));
    let stats = rx.recv_timeout(Duration::from_secs(20)).expect("the recorder stops within 20 s").unwrap();
    assert!(stats.messages["/flywheel/sample/fast"] > 100, "{:?}", stats.messages);
    h.stop();
    h.join().unwrap();
}

/// A tool that asks before the rig serves (the fault injector started with the rig) must wait
/// for the queryable within its timeout, not fail at once on the query nobody matched. The
/// queryable here appears 300 ms after the question; the answer must arrive, and a question
/// that nobody ever serves must fail with the key named.
#[test]
fn a_question_asked_before_the_queryable_exists_is_answered_once_it_does() {
    let n = net();
    let key = "flywheel/v1/late-rig/describe";
    let rig = n.rig.clone();
    let server = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        let q = rig.declare_queryable(key).wait().unwrap();
        let query = q.recv_timeout(Duration::from_secs(10)).unwrap().expect("the retried question");
        query.reply(key, b"here".to_vec()).wait().unwrap();
        // Keep the queryable until the reply is on its way.
        std::thread::sleep(Duration::from_millis(200));
    });
    let reply = node::ask(&n.peer, key, None, Duration::from_secs(10)).unwrap();
    assert_eq!(reply, b"here");
    server.join().unwrap();
    let e = node::ask(&n.peer, "flywheel/v1/nobody/describe", None, Duration::from_millis(300)).unwrap_err();
    assert!(e.to_string().contains("flywheel/v1/nobody/describe"), "{e}");
}

/// A physics error inside the service is said on the network before the service ends: a
/// `physics_error` event, then an invalid status with the reason, and the report up to the tick
/// that failed comes back with the error. (A minimum step larger than a touchdown needs makes the
/// integrator give up at the first contact after the bearings fail.)
#[test]
fn a_physics_error_is_published_and_reported_before_the_service_ends() {
    let n = net();
    let keys = RigKeys::new("err-rig").unwrap();
    let events = n.peer.declare_subscriber(keys.event()).wait().unwrap();
    let status =
        n.peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let _c = controller(&n, "err-rig", &[]);
    let set: Vec<String> = ["integrator.min_step_s=5e-6"].iter().map(|s| s.to_string()).collect();
    let (p, cfg) = config::load_rig(None, &set).unwrap();
    let p = config::with_case(&p, "I-3", &set).unwrap();
    let mut o = ServiceOptions::new("err-rig", LoopMode::Lockstep, cfg.tick_rate_hz);
    o.ticks = Some(5000);
    o.lockstep_timeout = Duration::from_secs(2);
    o.arm_timeout = Duration::from_secs(10);
    o.faults = vec![flywheel_hil::rig::faults::parse_fault("mb:all:power_loss@0.005").unwrap()];
    let out = service::start(p, cfg, &n.rig, o).unwrap().join().unwrap();
    let e = out.physics_error.as_deref().expect("the run ended with a physics error");
    eprintln!("{e}");
    assert!(e.contains("step size collapsed"), "{e}");
    let r = &out.report;
    assert!(!r.run.status.valid);
    assert!(
        r.run.status.invalid_reason.as_deref().is_some_and(|s| s.contains("physics error at tick")),
        "{r:?}"
    );
    // The bearings fail at tick 50; the error comes with the drop, long before the 5000 asked.
    assert!(
        r.run.status.ticks > 50 && r.run.status.ticks < 5000,
        "it ran until the touchdown: {} ticks",
        r.run.status.ticks
    );
    // The event came out before the end.
    let start = Instant::now();
    let mut seen = false;
    while !seen && start.elapsed() < Duration::from_secs(10) {
        if let Ok(Some(s)) = events.recv_timeout(Duration::from_millis(200)) {
            let m = pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()).unwrap();
            seen = m.kind == "physics_error" && m.detail_json.contains("step size collapsed");
        }
    }
    assert!(seen, "no physics_error event");
    let st = status_until(&status, "the invalid final status", |m| !m.valid);
    assert!(st.invalid_reason.contains("physics error"), "{}", st.invalid_reason);
}

/// A lockstep run whose magnetic bearings fail at 0.2 s, with a flood of generated hostile
/// messages (`transport::fuzz`) to every input while it is paused before the failure, or none.
fn fuzzed_run(per_target: u64) -> (ServiceOutput, Option<flywheel_hil::transport::fuzz::FloodReport>) {
    use flywheel_hil::transport::fuzz::{self, RigView, Target};
    const TICKS: u64 = 3000;
    let n = net();
    let id = "fuzz-rig";
    let keys = RigKeys::new(id).unwrap();
    let status =
        n.peer.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let _c = controller(&n, id, &[]);
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let limit = cfg.amb.radial.max_coil_current_a.max(cfg.amb.axial.max_coil_current_a);
    let mut o = ServiceOptions::new(id, LoopMode::Lockstep, cfg.tick_rate_hz);
    o.ticks = Some(TICKS);
    o.run_end_s = Some(TICKS as f64 / cfg.tick_rate_hz);
    o.faults = vec![flywheel_hil::rig::faults::parse_fault("mb:all:power_loss@0.2").unwrap()];
    let h = service::start(p, cfg, &n.rig, o).unwrap();
    if per_target == 0 {
        return (h.join().unwrap(), None);
    }
    status_until(&status, "a running loop", |m| m.header.as_ref().is_some_and(|h| h.tick >= 500));
    let control = |a| -> pb::ControlReply {
        ask(&n.peer, &keys.control(), pb::RigControl { action: Some(a), ..Default::default() }.to_wire())
    };
    let paused = control(pb::rig_control::Action::Pause(true));
    assert!(paused.error.is_empty() && paused.tick < 2000, "paused before the failure: {paused:?}");
    let view = RigView {
        controller_id: "reference".into(),
        epoch: 0,
        published: paused.tick,
        limit_a: limit,
        fault_ids: vec![1],
    };
    let f = fuzz::flood(&n.peer, &keys, &view, &Target::ALL, per_target, 0xf022).unwrap();
    let want = f.sent.rejected_messages();
    status_until(&status, "every message counted", |m| m.rejected_messages >= want);
    let resumed = control(pb::rig_control::Action::Resume(true));
    assert_eq!(resumed.tick, paused.tick, "nothing ran while paused");
    (h.join().unwrap(), Some(f))
}

/// Generated hostile traffic at every input of a lockstep rig — contract messages with arbitrary
/// values, unknown fields, truncations, bit flips, raw bytes and other types, 2,500 to each of
/// `command`, `fault`, `control` and `describe`: no panic, every reply as the contract says, every
/// message counted under its reason exactly, and the run (its failure and drop included) ends bit
/// for bit where the undisturbed run ends. (`cargo bench --bench fuzz` sends 10⁶.)
#[test]
fn generated_hostile_traffic_at_every_input_changes_no_bit_and_is_counted_exactly() {
    use flywheel_hil::transport::fuzz::{Target, Verdict};
    let (undisturbed, _) = fuzzed_run(0);
    let (out, f) = fuzzed_run(2500);
    let f = f.unwrap();
    let r = &out.report;
    eprintln!(
        "sent {:?}; {} replies as judged; report {}",
        f.sent,
        f.replies_as_judged,
        serde_json::to_string(r).unwrap()
    );
    assert_eq!(f.sent.total(), 10_000);
    assert_eq!(f.replies_as_judged, 7500, "every query answered as judged: {f:?}");
    assert_eq!((f.replies_otherwise, f.unanswered), (0, 0));
    assert_eq!(r.run.status.ticks, 3000);
    assert_eq!(out.rig.state_digest(), undisturbed.rig.state_digest(), "the flood changed the run");
    assert!(r.first_contact_s.is_some(), "the rotor dropped after the failure");
    assert_eq!(r.first_contact_s, undisturbed.report.first_contact_s, "on time");
    assert_eq!(r.rejected_messages, f.sent.rejected_messages(), "malformed and refused");
    assert_eq!(r.foreign_commands, f.sent.get(Target::Command, Verdict::Foreign));
    assert_eq!(r.run.status.stale_commands, f.sent.get(Target::Command, Verdict::Stale));
    assert_eq!(r.run.status.unpublished_commands, f.sent.get(Target::Command, Verdict::Unpublished));
    // The pause and the resume are control requests too.
    assert_eq!(r.fault_requests, f.sent.requests(Target::Fault));
    assert_eq!(r.control_requests, f.sent.requests(Target::Control) + 2);
    assert_eq!((r.rejected_commands, r.missed_commands, r.dropped_outputs), (0, 0, 0));
}

/// A zenoh router on loopback at `port` (multicast scouting off), opened in this process.
fn router(port: u16) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"router\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]")).unwrap();
    node::open(c).unwrap()
}

/// A client of the router at `port`.
fn router_client(port: u16) -> zenoh::Session {
    let mut c = node::loopback_config(&[], &[format!("tcp/127.0.0.1:{port}")]).unwrap();
    c.insert_json5("mode", "\"client\"").unwrap();
    node::open(c).unwrap()
}

/// The rig and its controller are clients of a zenoh router, which is closed mid-run and opened
/// again on the same port a second later. Both clients reconnect by themselves; the rig sees its
/// link and its controller go, waits (lockstep: simulated time stands still), arms again on the
/// sample it waited for once the controller answers, and says in events what happened and for how
/// long. The run goes on to its end, bit for bit where an undisturbed run ends.
#[test]
fn a_router_restart_mid_run_is_waited_out_reported_and_changes_no_bit_of_a_lockstep_run() {
    const TICKS: u64 = 4000;
    let undisturbed = lockstep_run(TICKS).rig.state_digest();
    let port = free_port();
    let first = router(port);
    let (rig_s, ctl_s, watch) = (router_client(port), router_client(port), router_client(port));
    let id = "routed-rig";
    let keys = RigKeys::new(id).unwrap();
    let status =
        watch.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    // The rig's events, heard on its own session: what it says while the link is down (and
    // before the watcher has reconnected) reaches a local subscriber all the same.
    let events = rig_s
        .declare_subscriber(keys.event())
        .with(zenoh::handlers::FifoChannel::new(10_000))
        .wait()
        .unwrap();
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    let _c = node::serve_controller(
        &ctl_s,
        id,
        "reference",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )
    .unwrap();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new(id, LoopMode::Lockstep, cfg.tick_rate_hz);
    o.ticks = Some(TICKS);
    o.arm_timeout = Duration::from_secs(30);
    let h = service::start(p, cfg, &rig_s, o).unwrap();
    let before =
        status_until(&status, "a running loop", |m| m.header.as_ref().is_some_and(|h| h.tick >= 1000));
    let tick_before = before.header.unwrap().tick;
    assert!(tick_before < TICKS - 500, "the restart comes mid-run (tick {tick_before})");
    first.close().wait().unwrap();
    drop(first);
    std::thread::sleep(Duration::from_secs(1));
    let _second = router(port);
    let out = h.join().unwrap();
    let r = &out.report;
    eprintln!("report {}", serde_json::to_string(r).unwrap());
    assert_eq!(r.run.status.ticks, TICKS, "the run went on to its end");
    assert_eq!(out.rig.state_digest(), undisturbed, "the outage changed the trajectory");
    assert_eq!((r.missed_commands, r.run.status.late_commands), (0, 0), "no tick ran without its answer");
    assert!(r.first_contact_s.is_none(), "levitated throughout");
    assert!(r.link_outages >= 1 && r.link_outage_s >= 0.9, "the outage is counted: {r:?}");
    assert!(r.controller_absences >= 1 && r.controller_absent_s >= 0.9, "the controller's absence: {r:?}");
    assert!(r.run.status.armings >= 2, "armed again after the outage: {}", r.run.status.armings);
    // Said in events: the loss as it happened, the return with how long it took.
    let deadline = Instant::now() + Duration::from_secs(10);
    let (mut lost, mut restored, mut back) = (None, None, None);
    while Instant::now() < deadline && (lost.is_none() || restored.is_none() || back.is_none()) {
        if let Ok(Some(s)) = events.recv_timeout(Duration::from_millis(100)) {
            let e = pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()).unwrap();
            let v: serde_json::Value = serde_json::from_str(&e.detail_json).unwrap();
            match e.kind.as_str() {
                "link_lost" => lost = Some(v),
                "link_restored" => restored = Some(v),
                "controller_back" => back = Some(v),
                _ => {}
            }
        }
    }
    assert!(lost.expect("a link_lost event")["tick"].as_u64().unwrap() >= tick_before);
    let restored = restored.expect("a link_restored event");
    assert!(restored["outage_s"].as_f64().unwrap() >= 0.9, "{restored}");
    assert!(restored["lost_at_tick"].as_u64().unwrap() >= tick_before, "{restored}");
    let back = back.expect("a controller_back event");
    assert_eq!(back["controller_id"], "reference");
    assert!(back["absent_s"].as_f64().unwrap() >= 0.9, "{back}");
}
