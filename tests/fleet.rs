//! Soak campaigns across a fleet of rigs, each a `serve` process of its own, all clients of one
//! zenoh router: the same scores bit for bit on one rig and on two, a rig killed mid-campaign
//! dropped and its episode run again elsewhere, the last rig's loss stopping the campaign with
//! what it scored, a rig started again under its id taken back into the campaign, a rig that
//! appears during a fleet's campaign taking episodes, and a detector serving one rig of two
//! scored absent on the other only; a rig leased to one campaign refusing another, naming the
//! holder, and free again once the lease is released or has run out on the rig's clock.
//! Loopback only, multicast scouting off, every wait bounded.

use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::soak::campaign::{Campaign, Episode};
use flywheel_hil::soak::{
    self, DetectorChoice, LeaseOptions, Progress, RigPlace, SoakError, SoakOptions, SoakReport,
};
use flywheel_hil::transport::node;

const BIN: &str = env!("CARGO_BIN_EXE_flywheel-hil");

fn endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

fn client(ep: &str) -> zenoh::Session {
    let mut c = node::loopback_config(&[], &[ep.to_string()]).unwrap();
    c.insert_json5("mode", "\"client\"").unwrap();
    node::open(c).unwrap()
}

/// A child process that is killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A rig serving as a client of the router at `ep`, as `fleet` starts them.
fn serve(ep: &str, id: &str) -> Proc {
    let c = Command::new(BIN)
        .args(["serve", "--client", "--connect", ep, "--rig-id", id, "--mode", "lockstep"])
        .args(["--command-timeout", "5"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    Proc(c)
}

/// A rig as `fleet` starts it, waiting for work (`--wait-for-work`), with a short arm timeout.
fn serve_waiting(ep: &str, id: &str, arm_timeout_s: &str) -> Proc {
    let c = Command::new(BIN)
        .args(["serve", "--client", "--connect", ep, "--rig-id", id, "--mode", "lockstep"])
        .args(["--command-timeout", "5", "--wait-for-work", "--arm-timeout", arm_timeout_s])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    Proc(c)
}

/// A router on a fresh loopback endpoint, one rig `id` behind it waiting for work (30 s arm
/// timeout), and a client session that has seen the rig's token: the lease tests' start.
struct OneRig {
    ep: String,
    _router: zenoh::Session,
    _rig: Proc,
    s: zenoh::Session,
}

fn one_waiting_rig(id: &str) -> OneRig {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let _rig = serve_waiting(&ep, id, "30");
    let s = client(&ep);
    token(&s, id, true);
    OneRig { ep, _router, _rig, s }
}

/// Waits until `n` statuses of `rig` in a row say it is not armed (no tick runs, no controller
/// drives it): status goes out ten times a second of the rig's own clock while it waits, so `n`
/// of them span n / 10 s of it, whatever this process's scheduling. Bounded.
fn unarmed_for(s: &zenoh::Session, rig: &str, n: usize) {
    use flywheel_hil::transport::codec::Wire;
    use zenoh::Wait as _;
    let keys = flywheel_hil::transport::keys::RigKeys::new(rig).unwrap();
    let status =
        s.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(256)).wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut run = 0;
    while run < n {
        assert!(
            Instant::now() < deadline,
            "`{rig}` did not wait unarmed for {n} statuses within 120 s ({run} so far)"
        );
        if let Ok(Some(m)) = status.recv_timeout(Duration::from_millis(500)) {
            let st =
                flywheel_hil::transport::pb::RigStatus::from_wire(m.payload().to_bytes().as_ref()).unwrap();
            run = if st.armed { 0 } else { run + 1 };
        }
    }
}

/// Rigs that wait for work: two rigs with a 1-s arm timeout and `--wait-for-work` wait unarmed
/// for 30 statuses each (3 s of their own clock, three times the arm timeout) and are still
/// there; a campaign then runs on both, each taking episodes, and scores what the same campaign
/// scores on a rig that never waited; after it both return to waiting (another 30 statuses)
/// instead of exiting.
#[test]
fn rigs_that_wait_for_work_outlast_the_arm_timeout_and_serve_the_campaign_that_comes() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let mut rigs = [serve_waiting(&ep, "idle-1", "1"), serve_waiting(&ep, "idle-2", "1")];
    let s = client(&ep);
    for id in ["idle-1", "idle-2"] {
        unarmed_for(&s, id, 30);
    }
    for r in &mut rigs {
        assert!(r.0.try_wait().unwrap().is_none(), "a waiting rig exited");
    }
    let eps = small(17, 8);
    let none = || Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let both = campaign(&s, named(&["idle-1", "idle-2"]), &eps, DetectorChoice::Reference, &[], none(), None)
        .unwrap();
    let (a, b) = (both.rigs["idle-1"].episodes, both.rigs["idle-2"].episodes);
    assert!(a > 0 && b > 0 && a + b == 8, "both rigs took episodes: {a} + {b}");
    assert!(both.lost_rigs.is_empty());
    let _fresh = serve(&ep, "fresh-1");
    let alone =
        campaign(&s, named(&["fresh-1"]), &eps, DetectorChoice::Reference, &[], none(), None).unwrap();
    assert_same_scores(&both, &alone);
    for id in ["idle-1", "idle-2"] {
        unarmed_for(&s, id, 30);
    }
    for r in &mut rigs {
        assert!(r.0.try_wait().unwrap().is_none(), "a rig whose campaign ended exited");
    }
}

/// A small campaign: short episodes of power losses and side loads, a quarter fault-free.
fn small(seed: u64, episodes: u32) -> Vec<Episode> {
    let text = format!(
        "seed = {seed}\nepisodes = {episodes}\nfault_free_share = 0.25\n[start]\nstate = \"levitated\"\nspeed_rev_per_min = 40000.0\n\
         [timing]\nonset_window_s = [0.02, 0.04]\nrun_on_s = 0.03\n\
         [[fault]]\nkind = \"mb_failure\"\nweight = 1.0\nwhich = [\"all\", \"top\"]\nfailure = [\"power_loss\", \"trip\"]\nstuck_voltage_v = [0.0, 0.0]\n\
         [[fault]]\nkind = \"side_load\"\nweight = 1.0\nbearing = [\"top\", \"bottom\"]\naxis = [\"x\", \"y\"]\nforce_n = [20.0, 60.0]\n"
    );
    Campaign::parse(&text, "test").unwrap().schedule()
}

/// A campaign on `rig` with the reference controller, run to its end or to `until`.
fn campaign(
    s: &zenoh::Session,
    rig: RigPlace,
    eps: &[Episode],
    detector: DetectorChoice,
    expect: &[&str],
    progress: Box<dyn FnMut(&Progress)>,
    until: Option<Instant>,
) -> Result<SoakReport, SoakError> {
    campaign_leased(s, rig, eps, detector, expect, progress, until, LeaseOptions::default())
}

/// [`campaign`] under `lease`.
#[allow(clippy::too_many_arguments)]
fn campaign_leased(
    s: &zenoh::Session,
    rig: RigPlace,
    eps: &[Episode],
    detector: DetectorChoice,
    expect: &[&str],
    progress: Box<dyn FnMut(&Progress)>,
    until: Option<Instant>,
    lease: LeaseOptions,
) -> Result<SoakReport, SoakError> {
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig,
        detector,
        detector_wait: Duration::from_secs(if expect.is_empty() { 10 } else { 2 }),
        expect: expect.iter().map(|d| d.to_string()).collect(),
        until,
        progress,
        lease,
    };
    soak::run(&p, &cfg, eps, 7, [s.clone(), s.clone()], opts)
}

fn named(ids: &[&str]) -> RigPlace {
    RigPlace::Remote(ids.iter().map(|d| d.to_string()).collect())
}

/// `soak.json` without what belongs to the run rather than to the scores: wall time, memory,
/// and which rigs took part.
fn scores(r: &SoakReport) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    for k in ["wall_time_s", "rss_start_mb", "rss_end_mb", "rigs", "lost_rigs"] {
        assert!(v.as_object_mut().unwrap().remove(k).is_some(), "soak.json has `{k}`");
    }
    // Only there when rigs joined after the start.
    v.as_object_mut().unwrap().remove("joined_rigs");
    v
}

fn assert_same_scores(a: &SoakReport, b: &SoakReport) {
    assert_eq!(a.digests, b.digests, "the same end states, bit for bit");
    assert_eq!(scores(a), scores(b), "the same soak.json but for the run's own facts");
    assert_eq!(a.records, b.records, "the same alarms at the same ticks");
}

/// `flywheel-hil fleet --rigs 2` starts a router and two rig processes; the same 12-episode
/// campaign runs on one of them and then on both, and scores the same bit for bit, both rigs
/// having taken episodes. Found by their liveliness tokens, the fleet is whole, and a campaign
/// past its deadline stops after the episodes in flight.
#[test]
fn a_campaign_on_one_rig_and_on_two_scores_the_same_bit_for_bit() {
    let ep = endpoint();
    let logs = tempfile::tempdir().unwrap();
    let fleet = Command::new(BIN)
        .args(["fleet", "--rigs", "2", "--listen", &ep, "--duration", "900"])
        .arg("--logs")
        .arg(logs.path())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let _fleet = Proc(fleet);
    // The router is up once its port accepts; the client then retries on its own.
    let up = Instant::now();
    while std::net::TcpStream::connect(ep.trim_start_matches("tcp/")).is_err() {
        assert!(up.elapsed() < Duration::from_secs(60), "the fleet's router never listened on {ep}");
        std::thread::sleep(Duration::from_millis(100));
    }
    let s = client(&ep);
    let eps = small(11, 12);
    let none = || Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let one = campaign(&s, named(&["fleet-1"]), &eps, DetectorChoice::Reference, &[], none(), None).unwrap();
    // Both rigs up: the first served the whole campaign meanwhile, the second must answer too.
    let two =
        campaign(&s, named(&["fleet-1", "fleet-2"]), &eps, DetectorChoice::Reference, &[], none(), None);
    let two = two.unwrap();
    // Found by their tokens, with a deadline already passed: the two episodes handed out at the
    // start finish, no more begin.
    let fleet = RigPlace::Fleet { wait: Duration::from_secs(30) };
    let found = campaign(&s, fleet, &eps, DetectorChoice::None, &[], none(), Some(Instant::now())).unwrap();
    eprintln!(
        "one: {}\ntwo: {}",
        serde_json::to_string(&one.rigs).unwrap(),
        serde_json::to_string(&two.rigs).unwrap()
    );
    assert_eq!(one.episodes, 12);
    assert_eq!(one.rigs["fleet-1"].episodes, 12);
    assert_same_scores(&one, &two);
    let (a, b) = (two.rigs["fleet-1"].episodes, two.rigs["fleet-2"].episodes);
    assert!(a > 0 && b > 0 && a + b == 12, "both rigs took episodes: {a} + {b}");
    assert_eq!(two.ran_on.iter().filter(|r| *r == "fleet-2").count() as u64, b);
    assert!(two.lost_rigs.is_empty());
    assert_eq!(found.rigs.keys().collect::<Vec<_>>(), ["fleet-1", "fleet-2"], "the fleet is found whole");
    assert_eq!((found.episodes, found.planned_episodes), (2, 12), "stopped at its deadline");
    assert_eq!(found.digests, one.digests[..2]);
}

/// Two rigs; the second is killed (SIGKILL) when three episodes are done. It is dropped, the
/// episode it held runs again on the first, and the campaign's scores are those of an undisturbed
/// campaign on the first alone. Then the first is killed two episodes into a campaign of its
/// own: no rig is left, and the error holds the two episodes scored.
#[test]
fn a_killed_rig_is_dropped_its_episode_runs_again_elsewhere_and_the_last_loss_stops_the_campaign() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let first = Arc::new(Mutex::new(Some(serve(&ep, "loss-1"))));
    let second = Arc::new(Mutex::new(Some(serve(&ep, "loss-2"))));
    let s = client(&ep);
    let eps = small(13, 12);
    let calm = campaign(&s, named(&["loss-1"]), &eps, DetectorChoice::Reference, &[], Box::new(|_| {}), None)
        .unwrap();
    let kill_at = |rig: Arc<Mutex<Option<Proc>>>, at: u64| -> Box<dyn FnMut(&Progress)> {
        Box::new(move |p: &Progress| {
            if p.done == at {
                drop(rig.lock().unwrap().take());
            }
        })
    };
    let t = Instant::now();
    let hit = campaign(
        &s,
        named(&["loss-1", "loss-2"]),
        &eps,
        DetectorChoice::Reference,
        &[],
        kill_at(second, 3),
        None,
    )
    .unwrap();
    eprintln!("lost: {:?} ({:.1} s)", hit.lost_rigs, t.elapsed().as_secs_f64());
    assert_eq!(hit.lost_rigs.len(), 1, "{:?}", hit.lost_rigs);
    assert_eq!(hit.lost_rigs[0].rig_id, "loss-2");
    assert!(hit.rigs["loss-2"].dropped.is_some());
    let rerun = hit.lost_rigs[0].episode;
    let pos = eps.iter().position(|e| e.index == rerun).unwrap();
    assert_eq!(hit.ran_on[pos], "loss-1", "the lost rig's episode ran again on the other");
    assert_eq!(hit.lost_rigs[0].rerun_on.as_deref(), Some("loss-1"), "and the report says so");
    assert_eq!(hit.episodes, 12);
    assert_same_scores(&calm, &hit);

    let err = campaign(&s, named(&["loss-1"]), &eps, DetectorChoice::Reference, &[], kill_at(first, 2), None);
    let Err(SoakError::NoRigLeft { report }) = err else { panic!("expected no rig left: {err:?}") };
    let said = SoakError::NoRigLeft { report: report.clone() }.to_string();
    assert!(said.contains("no rig left after 2 of 12 episodes") && said.contains("loss-1"), "{said}");
    assert_eq!(report.episodes, 2);
    assert_eq!(report.digests, calm.digests[..2], "what was scored before the loss stands");
    assert_eq!(report.records["reference"][..], calm.records["reference"][..2]);
}

/// An external detector serving one rig of two is scored absent on the other rig's episodes
/// only; one serving both is present throughout; their alarms name their rig.
#[test]
fn a_detector_serving_one_rig_of_two_is_scored_absent_on_the_other_only() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let _rigs = [serve(&ep, "det-1"), serve(&ep, "det-2")];
    let detector = |rigs: &str, id: &str| {
        let c = Command::new(env!("CARGO_BIN_EXE_reference-detector"))
            .args(["--rig-id", rigs, "--detector-id", id, "--client", "--connect", &ep, "--duration", "600"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        Proc(c)
    };
    let _one = detector("det-1", "one");
    let _both = detector("det-1,det-2", "both");
    let s = client(&ep);
    let eps = small(17, 12);
    let r = campaign(
        &s,
        named(&["det-1", "det-2"]),
        &eps,
        DetectorChoice::External,
        &["one", "both"],
        Box::new(|_| {}),
        None,
    )
    .unwrap();
    let on_2 = r.ran_on.iter().filter(|id| *id == "det-2").count() as u64;
    eprintln!("det-2 ran {on_2} of 12; one: {:?}", r.detectors["one"]);
    assert!(on_2 > 0 && on_2 < 12, "both rigs took episodes: {on_2} on det-2");
    let (one, both) = (&r.detectors["one"], &r.detectors["both"]);
    assert_eq!((one.absent_episodes, one.scored_episodes), (on_2, 12 - on_2), "absent on det-2 only");
    assert_eq!((both.absent_episodes, both.scored_episodes), (0, 12), "present on both");
    // The power losses it saw, it detected.
    let (inj, det): (u64, u64) =
        one.classes.values().map(|c| (c.injected, c.detected)).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    assert!(inj > 0 && det > 0, "{one:?}");
}

/// `soak --rigs` from the command line against one rig that is killed mid-campaign: the job
/// fails saying no rig is left, and `soak.json` and `soak.md` hold the episodes scored before.
#[test]
fn the_soak_command_whose_last_rig_dies_says_so_and_writes_what_it_scored() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let rig = serve(&ep, "cli-1");
    let out = tempfile::tempdir().unwrap();
    let soak = Command::new(BIN)
        .args(["soak", "--rigs", "cli-1", "--client", "--connect", &ep, "--episodes", "400"])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Some episodes in (each starts a new epoch of the rig), the rig dies. Watched, not timed:
    // on a loaded machine the campaign may take seconds to find the rig.
    let watcher = client(&ep);
    let keys = flywheel_hil::transport::keys::RigKeys::new("cli-1").unwrap();
    let query = {
        use flywheel_hil::transport::codec::Wire;
        use flywheel_hil::transport::pb;
        pb::RigControl { action: Some(pb::rig_control::Action::Query(true)), ..Default::default() }.to_wire()
    };
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        use flywheel_hil::transport::codec::Wire;
        let epoch = node::ask(&watcher, &keys.control(), Some(query.clone()), Duration::from_secs(10))
            .ok()
            .and_then(|b| flywheel_hil::transport::pb::ControlReply::from_wire(b.as_slice()).ok())
            .map_or(0, |r| r.epoch);
        if epoch >= 3 {
            break;
        }
        assert!(Instant::now() < deadline, "the campaign did not start episodes on cli-1 within 120 s");
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(rig);
    let done = soak.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(!done.status.success(), "the job fails when no rig is left");
    assert!(stderr.contains("no rig left after") && stderr.contains("cli-1"), "{stderr}");
    assert!(stderr.contains("soak.json holds what it scored"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("soak.json")).unwrap()).unwrap();
    let (ran, planned) = (report["episodes"].as_u64().unwrap(), report["planned_episodes"].as_u64().unwrap());
    assert_eq!(planned, 400);
    assert!(ran < 400, "{ran} episodes");
    assert_eq!(report["rigs"]["cli-1"]["episodes"].as_u64(), Some(ran));
    assert_eq!(report["lost_rigs"][0]["rig_id"], "cli-1");
    assert!(report["lost_rigs"][0]["rerun_on"].is_null(), "no rig left to run it again");
    let md = std::fs::read_to_string(out.path().join("soak.md")).unwrap();
    assert!(md.contains(&format!("{ran} of the campaign's 400 episodes ran")), "{md}");
    assert!(md.contains("the campaign ended before the episode ran again"), "{md}");
}

/// Waits until `s` sees rig `id`'s liveliness token (`up`) or no longer sees it. Bounded.
fn token(s: &zenoh::Session, id: &str, up: bool) {
    use zenoh::Wait as _;
    let keys = flywheel_hil::transport::keys::RigKeys::new(id).unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let replies =
            s.liveliness().get(keys.alive_rig()).timeout(Duration::from_millis(500)).wait().unwrap();
        if replies.recv().is_ok_and(|r| r.result().is_ok()) == up {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "`{id}`'s token did not {} within 120 s",
            if up { "come" } else { "go" }
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Two rigs; two episodes in, the second is stopped and a new `serve` under its id is started;
/// once its token is up the first is stopped for good, so the campaign can end only on the rig
/// that came back. It is checked, takes the episodes left (the ones both lost held included),
/// and the report says it was dropped and came back; the scores are those of the first rig alone.
#[test]
fn a_rig_started_again_under_its_id_is_taken_back_and_runs_the_rest_with_the_same_scores() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let first = Arc::new(Mutex::new(Some(serve(&ep, "back-1"))));
    let second = Arc::new(Mutex::new(Some(serve(&ep, "back-2"))));
    let returned = Arc::new(Mutex::new(None));
    let s = client(&ep);
    let eps = small(19, 12);
    let none = Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let calm = campaign(&s, named(&["back-1"]), &eps, DetectorChoice::Reference, &[], none, None).unwrap();
    let (f, sc, r2, e2, s2) = (first.clone(), second.clone(), returned.clone(), ep.clone(), s.clone());
    let mut once = false;
    let progress = Box::new(move |p: &Progress| {
        if p.done >= 2 && !once {
            once = true;
            drop(sc.lock().unwrap().take());
            token(&s2, "back-2", false);
            *r2.lock().unwrap() = Some(serve(&e2, "back-2"));
            token(&s2, "back-2", true);
            drop(f.lock().unwrap().take());
        }
    });
    let hit =
        campaign(&s, named(&["back-1", "back-2"]), &eps, DetectorChoice::Reference, &[], progress, None)
            .unwrap();
    eprintln!(
        "rigs: {}\nlost: {:?}\njoined: {:?}",
        serde_json::to_string(&hit.rigs).unwrap(),
        hit.lost_rigs,
        hit.joined_rigs
    );
    assert_eq!(hit.episodes, 12);
    assert_same_scores(&calm, &hit);
    let back = hit.lost_rigs.iter().find(|l| l.rig_id == "back-2").expect("back-2 was dropped");
    let from = back.rejoined_at_episode.expect("back-2 came back");
    assert!(hit.joined_rigs.iter().any(|j| j.rig_id == "back-2" && j.returned && j.first_episode == from));
    assert_eq!(hit.rigs["back-2"].rejoins, 1);
    let gone = hit.lost_rigs.iter().find(|l| l.rig_id == "back-1").expect("back-1 was dropped");
    assert_eq!(gone.rerun_on.as_deref(), Some("back-2"), "its episode ran on the rig that came back");
    assert!(gone.rejoined_at_episode.is_none());
    let pos = eps.iter().position(|e| e.index == from).unwrap();
    assert_eq!(hit.ran_on[pos], "back-2");
    let after = hit.ran_on[pos..].iter().filter(|r| *r == "back-2").count();
    assert!(after >= 1 && hit.rigs["back-2"].episodes >= after as u64, "{after} episodes after its return");
    let json = serde_json::to_value(&hit).unwrap();
    assert_eq!(json["joined_rigs"][0]["rig_id"], "back-2");
}

/// A fleet campaign found one rig at its start; two episodes in a second rig starts, and once
/// its token is up the first is stopped. The newcomer is checked, joins, and runs the rest, with
/// the scores of the first rig alone.
#[test]
fn a_rig_that_appears_during_a_fleet_campaign_joins_it_and_takes_episodes() {
    let ep = endpoint();
    let _router = flywheel_hil::app::fleet::router(&ep).unwrap();
    let first = Arc::new(Mutex::new(Some(serve(&ep, "join-1"))));
    let newcomer = Arc::new(Mutex::new(None));
    let s = client(&ep);
    token(&s, "join-1", true);
    let eps = small(23, 10);
    let none = Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let calm = campaign(&s, named(&["join-1"]), &eps, DetectorChoice::Reference, &[], none, None).unwrap();
    let (f, n2, e2, s2) = (first.clone(), newcomer.clone(), ep.clone(), s.clone());
    let mut once = false;
    let joined = Arc::new(Mutex::new(0u64));
    let j2 = joined.clone();
    let progress = Box::new(move |p: &Progress| {
        *j2.lock().unwrap() = p.joined;
        if p.done >= 2 && !once {
            once = true;
            *n2.lock().unwrap() = Some(serve(&e2, "join-2"));
            token(&s2, "join-2", true);
            drop(f.lock().unwrap().take());
        }
    });
    let fleet = RigPlace::Fleet { wait: Duration::from_secs(30) };
    let hit = campaign(&s, fleet, &eps, DetectorChoice::Reference, &[], progress, None).unwrap();
    eprintln!("rigs: {}\njoined: {:?}", serde_json::to_string(&hit.rigs).unwrap(), hit.joined_rigs);
    assert_eq!(hit.episodes, 10);
    assert_same_scores(&calm, &hit);
    assert!(hit.rigs["join-2"].episodes > 0, "the newcomer took episodes");
    let j = hit.joined_rigs.iter().find(|j| j.rig_id == "join-2").expect("join-2 joined");
    assert!(!j.returned, "new to the campaign");
    assert_eq!(*joined.lock().unwrap(), 1, "the progress saw it join");
    assert!(hit.lost_rigs.iter().any(|l| l.rig_id == "join-1" && l.rerun_on.as_deref() == Some("join-2")));
}

/// Waits until a status of `rig` satisfies `ok` (the rig sends ten a second, paused or not, on
/// its own clock). Bounded.
fn status_until(
    s: &zenoh::Session,
    rig: &str,
    what: &str,
    ok: impl Fn(&flywheel_hil::transport::pb::RigStatus) -> bool,
) {
    use flywheel_hil::transport::codec::Wire;
    use zenoh::Wait as _;
    let keys = flywheel_hil::transport::keys::RigKeys::new(rig).unwrap();
    let status =
        s.declare_subscriber(keys.status()).with(zenoh::handlers::RingChannel::new(64)).wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        assert!(Instant::now() < deadline, "`{rig}`'s status did not say {what} within 120 s");
        if let Ok(Some(m)) = status.recv_timeout(Duration::from_millis(500)) {
            let st =
                flywheel_hil::transport::pb::RigStatus::from_wire(m.payload().to_bytes().as_ref()).unwrap();
            if ok(&st) {
                return;
            }
        }
    }
}

/// The lease on the rig itself: claimed by one campaign, every request that drives the rig from
/// another (or from none) is refused naming the holder and when its lease expires, a query is
/// not, and the status says who holds it; malformed leases get a reason and change nothing; the
/// holder releases it, and a short lease runs out on the rig's own clock, after which another
/// campaign claims the rig.
#[test]
fn a_leased_rig_refuses_other_campaigns_naming_the_holder_until_released_or_expired() {
    use flywheel_hil::transport::codec::Wire;
    use flywheel_hil::transport::pb::{self, rig_control::Action};
    let OneRig { s, .. } = &one_waiting_rig("lease-r");
    let keys = flywheel_hil::transport::keys::RigKeys::new("lease-r").unwrap();
    let ask_bytes = |bytes: Vec<u8>| {
        let b = node::ask(s, &keys.control(), Some(bytes), Duration::from_secs(30)).unwrap();
        pb::ControlReply::from_wire(b.as_slice()).unwrap()
    };
    let ask = |campaign: &str, a: Action| {
        ask_bytes(pb::RigControl { action: Some(a), campaign_id: campaign.into() }.to_wire())
    };
    let lease = |holder: &str, d: f64| Action::Lease(pb::Lease { holder: holder.into(), duration_s: d });
    let r = ask("camp-a", lease("first campaign", 300.0));
    assert!(r.error.is_empty(), "{}", r.error);
    assert_eq!(r.lease_holder, "first campaign");
    assert!(r.lease_expires_in_s > 0.0 && r.lease_expires_in_s <= 300.0, "{}", r.lease_expires_in_s);
    status_until(s, "lease-r", "the lease", |st| {
        st.lease_holder == "first campaign" && st.lease_expires_in_s > 0.0
    });
    let others = [
        ("camp-b", Action::Pause(true)),
        ("", Action::ResetTo(pb::ResetTo::default())),
        ("camp-b", Action::SetSpeedRevPerMin(1000.0)),
        ("camp-b", Action::TakeOver("intruder".into())),
        ("", Action::Resume(true)),
        ("camp-b", lease("second campaign", 5.0)),
        ("camp-b", Action::ReleaseLease(true)),
    ];
    for (who, a) in others {
        let what = format!("{a:?} from `{who}`");
        let e = ask(who, a).error;
        assert!(e.contains("leased to `first campaign`") && e.contains("expires in"), "{what}: {e}");
    }
    let q = ask("camp-b", Action::Query(true));
    assert!(q.error.is_empty() && q.lease_holder == "first campaign", "a query is answered: {q:?}");
    assert!(ask("camp-a", Action::Pause(true)).error.is_empty(), "the holder drives the rig");
    // Malformed: a reason each, and the lease as it was.
    let bad = [
        ("", lease("h", 5.0), "campaign_id must not be empty"),
        ("camp-a", lease("", 5.0), "holder must not be empty"),
        ("camp-a", lease("two\nlines", 5.0), "printable"),
        ("camp-a", lease("h", f64::NAN), "duration_s = NaN"),
        ("camp-a", lease("h", -3.0), "more than 0"),
        ("camp-a", lease("h", 1e12), "at most 3600"),
        (&*"c".repeat(500), lease("h", 5.0), "at most 128"),
        ("camp-a", Action::ReleaseLease(false), "must be `true`"),
    ];
    for (who, a, said) in bad {
        let e = ask(who, a).error;
        assert!(e.contains(said), "expected `{said}`: {e}");
    }
    let e = ask_bytes(vec![0x42, 0xff, 0x07]).error;
    assert!(e.contains("not a RigControl"), "{e}");
    let q = ask("camp-a", Action::Query(true));
    assert!(q.error.is_empty() && q.lease_holder == "first campaign", "still held, still answering: {q:?}");
    // Released by its holder: free.
    let r = ask("camp-a", Action::ReleaseLease(true));
    assert!(r.error.is_empty() && r.lease_holder.is_empty(), "{r:?}");
    // A short lease runs out by the rig's own clock; then another campaign claims the rig.
    assert!(ask("camp-b", lease("short campaign", 0.5)).error.is_empty());
    status_until(s, "lease-r", "no lease", |st| st.lease_holder.is_empty());
    let r = ask("camp-a", lease("first campaign", 5.0));
    assert!(r.error.is_empty() && r.lease_holder == "first campaign", "{r:?}");
}

/// Two campaigns on one rig: while the first runs (held after its first episode), a second is
/// refused with an error naming the rig and the first's holder; once the first has ended (and
/// released its lease) a third runs on the rig, with the first's scores.
#[test]
fn a_second_campaign_is_refused_a_leased_rig_naming_its_holder_and_gets_it_once_the_first_ends() {
    let OneRig { s, .. } = &one_waiting_rig("own-1");
    let eps = small(29, 4);
    let (at_tx, at_rx) = std::sync::mpsc::channel::<()>();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let first = {
        let (s, eps) = (s.clone(), eps.clone());
        std::thread::spawn(move || {
            let mut once = false;
            let progress = Box::new(move |p: &Progress| {
                if p.done == 1 && !once {
                    once = true;
                    at_tx.send(()).unwrap();
                    let _ = go_rx.recv_timeout(Duration::from_secs(300));
                }
            });
            let lease = LeaseOptions::new("first campaign");
            campaign_leased(
                &s,
                named(&["own-1"]),
                &eps,
                DetectorChoice::Reference,
                &[],
                progress,
                None,
                lease,
            )
        })
    };
    at_rx.recv_timeout(Duration::from_secs(180)).expect("the first campaign ran an episode");
    let none = || Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let second = LeaseOptions::new("second campaign");
    let err =
        campaign_leased(s, named(&["own-1"]), &eps, DetectorChoice::Reference, &[], none(), None, second);
    let Err(e @ SoakError::AllLeased { .. }) = err else { panic!("expected every rig leased: {err:?}") };
    let said = e.to_string();
    eprintln!("{said}");
    assert!(
        said.contains("`own-1`")
            && said.contains("leased to `first campaign`")
            && said.contains("expires in"),
        "{said}"
    );
    go_tx.send(()).unwrap();
    let one = first.join().unwrap().unwrap();
    assert_eq!(one.episodes, 4);
    let third = LeaseOptions::new("third campaign");
    let again =
        campaign_leased(s, named(&["own-1"]), &eps, DetectorChoice::Reference, &[], none(), None, third)
            .unwrap();
    assert_same_scores(&one, &again);
}

/// `soak --lease 2` killed mid-campaign: its rig stays leased to it (the status names the soak
/// process's holder) until the lease runs out on the rig's clock; then a campaign claims the rig
/// and runs.
#[test]
fn a_killed_campaign_s_lease_runs_out_and_its_rig_can_be_claimed() {
    let OneRig { ep, s, .. } = &one_waiting_rig("orphan-1");
    let out = tempfile::tempdir().unwrap();
    let soak = Command::new(BIN)
        .args([
            "soak",
            "--rigs",
            "orphan-1",
            "--client",
            "--connect",
            ep,
            "--episodes",
            "400",
            "--lease",
            "2",
        ])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let soak = Proc(soak);
    let holder = format!("out {}", out.path().display());
    status_until(s, "orphan-1", "the soak's lease", |st| {
        st.lease_holder.starts_with("soak on ") && st.lease_holder.ends_with(&holder)
    });
    drop(soak);
    status_until(s, "orphan-1", "no lease", |st| st.lease_holder.is_empty());
    let none = Box::new(|_: &Progress| {}) as Box<dyn FnMut(&Progress)>;
    let r =
        campaign(s, named(&["orphan-1"]), &small(31, 2), DetectorChoice::Reference, &[], none, None).unwrap();
    assert_eq!(r.episodes, 2);
}
