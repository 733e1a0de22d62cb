//! Soak testing: the scorer against synthetic alarm streams with known answers, the campaign
//! schedule, episodes that leave nothing behind, reproducible scores, the reference detector in
//! another process, and a detector that drops out. Loopback zenoh, lockstep, bounded waits.

use std::process::{Command, Stdio};
use std::time::Duration;

use flywheel_hil::config;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::soak::campaign::{Campaign, Episode};
use flywheel_hil::soak::score::{score, AlarmRecord, EpisodeRecord, Label};
use flywheel_hil::soak::{self, DetectorChoice, SoakOptions, SoakReport};
use flywheel_hil::transport::node;

const RATE: f64 = 10_000.0;

fn episode(index: u32, fault: Option<(&str, u64)>, alarms: &[(u64, &str)]) -> EpisodeRecord {
    EpisodeRecord {
        index,
        ticks: 2000,
        tick_rate_hz: RATE,
        label: fault.map(|(class, onset_tick)| Label {
            class: class.into(),
            location: "top".into(),
            onset_tick,
            first_contact_s: None,
        }),
        alarms: alarms
            .iter()
            .map(|&(tick, class)| AlarmRecord {
                tick,
                class: class.into(),
                location: String::new(),
                raised: true,
            })
            .collect(),
        present: true,
        state_digest: 0,
    }
}

/// Four fault episodes (two classes) and two fault-free ones, alarmed as `alarm` says.
fn synthetic(alarm: impl Fn(Option<(&str, u64)>) -> Vec<(u64, &'static str)>) -> Vec<EpisodeRecord> {
    let faults = [
        Some(("mb_failure", 500)),
        Some(("side_load", 800)),
        None,
        Some(("mb_failure", 1000)),
        None,
        Some(("side_load", 600)),
    ];
    faults.iter().enumerate().map(|(i, &f)| episode(i as u32, f, &alarm(f))).collect()
}

#[test]
fn the_scorer_gives_the_known_answers_on_synthetic_alarm_streams() {
    // Perfect: each fault named at its onset tick; nothing else.
    let s = score("perfect", &synthetic(|f| f.map(|(c, t)| vec![(t, leak(c))]).unwrap_or_default()));
    assert_eq!((s.classes["mb_failure"].injected, s.classes["mb_failure"].detected), (2, 2));
    assert_eq!(s.classes["side_load"].detected, 2);
    assert_eq!(s.classes["mb_failure"].latency_s_max, Some(0.0));
    assert_eq!(s.false_alarms, 0);
    assert_eq!(s.confusion["side_load"]["side_load"], 2);
    // Fault-free exposure: two whole episodes plus the time before each onset.
    let exposure = (2.0 * 2000.0 + 500.0 + 800.0 + 1000.0 + 600.0) / RATE;
    assert!((s.fault_free_exposure_s - exposure).abs() < 1e-12);

    // Silent: every fault missed, no false alarm.
    let s = score("silent", &synthetic(|_| vec![]));
    assert_eq!(s.classes["mb_failure"].detected + s.classes["side_load"].detected, 0);
    assert_eq!(s.false_alarms, 0);
    assert_eq!(s.confusion["mb_failure"]["none"], 2);
    assert_eq!(s.classes["mb_failure"].latency_s_p50, None);

    // Always alarming (every 100 ticks, naming mb_failure): mb failures "detected" at once,
    // side loads misclassified, and every alarm before an onset or without a fault false.
    let always = |_: Option<(&str, u64)>| (1..=20).map(|k| (k * 100, "mb_failure")).collect::<Vec<_>>();
    let s = score("always", &synthetic(always));
    assert_eq!(s.classes["mb_failure"].detected, 2);
    assert_eq!(s.classes["side_load"].detected, 0);
    assert_eq!(s.confusion["side_load"]["mb_failure"], 2);
    // Before the onsets: 4 (500) + 7 (800) + 9 (1000) + 5 (600) ticks' worth; fault-free: 2 × 20.
    assert_eq!(s.false_alarms, 4 + 7 + 9 + 5 + 40);
    assert!((s.false_alarms_per_hour - 65.0 * 3600.0 / exposure).abs() < 1e-6);

    // Late by a fixed 250 ticks (25 ms): every latency is exactly that.
    let s = score("late", &synthetic(|f| f.map(|(c, t)| vec![(t + 250, leak(c))]).unwrap_or_default()));
    for c in ["mb_failure", "side_load"] {
        let k = &s.classes[c];
        assert_eq!(k.detected, 2);
        for v in [k.latency_s_p50, k.latency_s_p95, k.latency_s_max] {
            assert!((v.unwrap() - 0.025).abs() < 1e-12, "{c}: {v:?}");
        }
    }

    // Wrong class: side loads called mb failures and vice versa.
    let swap = |c: &str| if c == "mb_failure" { "side_load" } else { "mb_failure" };
    let s = score("wrong", &synthetic(|f| f.map(|(c, t)| vec![(t + 10, swap(c))]).unwrap_or_default()));
    assert_eq!(s.classes["mb_failure"].detected + s.classes["side_load"].detected, 0);
    assert_eq!(s.confusion["mb_failure"]["side_load"], 2);
    assert_eq!(s.confusion["side_load"]["mb_failure"], 2);
    assert_eq!(s.false_alarms, 0, "a wrong class after the onset is a misclassification, not a false alarm");

    // Absent episodes are left out, not counted as misses.
    let mut v = synthetic(|_| vec![]);
    v[0].present = false;
    let s = score("partial", &v);
    assert_eq!((s.absent_episodes, s.scored_episodes), (1, 5));
    assert_eq!(s.classes["mb_failure"].injected, 1);
    assert!((s.absent_time_s - 0.2).abs() < 1e-12);
}

fn leak(s: &str) -> &'static str {
    match s {
        "mb_failure" => "mb_failure",
        _ => "side_load",
    }
}

#[test]
fn the_schedule_is_a_function_of_the_seed_and_bad_campaigns_name_the_key() {
    let c = Campaign::load(None).unwrap();
    assert_eq!(c.schedule(), c.schedule());
    let other = Campaign { seed: c.seed + 1, ..c.clone() };
    assert_ne!(c.schedule(), other.schedule());
    let s = Campaign { episodes: 400, ..c.clone() }.schedule();
    let free = s.iter().filter(|e| e.fault.is_none()).count() as f64 / 400.0;
    assert!((free - c.fault_free_share).abs() < 0.08, "fault-free share {free}");
    for e in &s {
        if let Some(f) = &e.fault {
            assert!((c.timing.onset_window_s[0]..=c.timing.onset_window_s[1]).contains(&f.onset_s));
            assert!(flywheel_hil::rig::faults::parse_fault(&f.spec).is_ok(), "{}", f.spec);
            assert!((e.duration_s - (f.onset_s + c.timing.run_on_s)).abs() < 1e-12);
        }
    }
    let classes: std::collections::BTreeSet<_> =
        s.iter().filter_map(|e| e.fault.as_ref().map(|f| f.class.as_str())).collect();
    assert_eq!(classes.len(), 5, "every class drawn: {classes:?}");

    let text = flywheel_hil::soak::campaign::DEFAULT_CAMPAIGN_TOML;
    for (from, to, key) in [
        ("fault_free_share = 0.25", "fault_free_share = 1.5", "fault_free_share"),
        ("state = \"levitated\"", "state = \"floating\"", "start.state"),
        ("run_on_s = 0.1", "run_on_s = -1", "timing.run_on_s"),
        ("axis = [\"x\", \"y\"]", "axis = [\"z\"]", "fault[1] (side_load)"),
        ("body = [\"motor\", \"flywheel\"]", "body = []", "fault[3] (unbalance).body"),
    ] {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "{from}");
        let e = Campaign::parse(&bad, "test").unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
}

struct Net {
    ep: String,
    sessions: [zenoh::Session; 2],
}

fn net() -> Net {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], std::slice::from_ref(&ep)).unwrap()).unwrap();
    Net { ep, sessions: [rig, peer] }
}

fn run(episodes: &[Episode], detector: DetectorChoice, expect: &[&str], n: Net) -> SoakReport {
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig: soak::RigPlace::Here,
        detector,
        detector_wait: Duration::from_secs(10),
        expect: expect.iter().map(|s| s.to_string()).collect(),
        until: None,
        lease: Default::default(),
        progress: Box::new(|_| {}),
    };
    soak::run(&p, &cfg, episodes, 7, n.sessions, opts).unwrap()
}

/// A small campaign: short episodes, the given fault mix.
fn small(seed: u64, episodes: u32, mix: &str, free: f64) -> Vec<Episode> {
    let text = format!(
        "seed = {seed}\nepisodes = {episodes}\nfault_free_share = {free}\n[start]\nstate = \"levitated\"\nspeed_rev_per_min = 40000.0\n\
         [timing]\nonset_window_s = [0.02, 0.04]\nrun_on_s = 0.03\n{mix}"
    );
    Campaign::parse(&text, "test").unwrap().schedule()
}

const MIX: &str = "[[fault]]\nkind = \"mb_failure\"\nweight = 1.0\nwhich = [\"all\", \"top\"]\nfailure = [\"power_loss\", \"trip\"]\nstuck_voltage_v = [0.0, 0.0]\n\
    [[fault]]\nkind = \"side_load\"\nweight = 1.0\nbearing = [\"top\", \"bottom\"]\naxis = [\"x\", \"y\"]\nforce_n = [20.0, 60.0]\n";

#[test]
fn an_episode_runs_the_same_first_or_after_others_and_the_same_seed_scores_the_same() {
    let eps = small(11, 4, MIX, 0.25);
    let a = run(&eps, DetectorChoice::Reference, &[], net());
    let b = run(&eps, DetectorChoice::Reference, &[], net());
    assert_eq!(a.digests, b.digests, "same seed, same physics, bit for bit");
    assert_eq!(serde_json::to_value(&a.classes).unwrap(), serde_json::to_value(&b.classes).unwrap());
    assert_eq!(a.confusion, b.confusion);
    assert_eq!(a.false_alarms, b.false_alarms);
    assert_eq!(a.records["reference"], b.records["reference"], "the same alarms at the same ticks");
    // The last episode alone: the same end state as after the three before it.
    let alone = run(&eps[3..], DetectorChoice::None, &[], net());
    assert_eq!(alone.digests[0], a.digests[3], "a reset leaves nothing behind");
    // And the silent detector's score is the known answer.
    assert_eq!(alone.false_alarms, 0);
    assert!(alone.classes.values().all(|c| c.detected == 0));
}

fn detector_process(ep: &str, extra: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_reference-detector"))
        .args(["--rig-id", "soak", "--detector-id", "ext", "--connect", ep, "--duration", "120"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn the_reference_detector_in_another_process_detects_every_power_loss_and_no_false_alarm() {
    let mix = "[[fault]]\nkind = \"mb_failure\"\nweight = 1.0\nwhich = [\"all\"]\nfailure = [\"power_loss\"]\nstuck_voltage_v = [0.0, 0.0]\n";
    let eps = small(5, 6, mix, 0.5);
    let faults = eps.iter().filter(|e| e.fault.is_some()).count() as u64;
    assert!((1..6).contains(&faults), "a mix of faulty and fault-free episodes: {faults}");
    let n = net();
    let mut child = detector_process(&n.ep, &[]);
    std::thread::sleep(Duration::from_millis(500));
    let r = run(&eps, DetectorChoice::External, &["ext"], n);
    let _ = child.kill();
    let _ = child.wait();
    eprintln!("{}", serde_json::to_string(&r).unwrap());
    assert_eq!(r.detector, "ext");
    assert_eq!(r.absent_episodes, 0);
    let c = &r.classes["mb_failure"];
    assert_eq!((c.injected, c.detected), (faults, faults), "every power loss detected");
    assert!(c.latency_s_max.unwrap() < 0.005, "within 5 ms of the onset: {c:?}");
    assert_eq!(r.false_alarms, 0, "no alarm in the fault-free episodes");
}

#[test]
fn a_detector_that_drops_out_is_reported_absent_not_silent() {
    let eps = small(9, 5, MIX, 0.0);
    let n = net();
    // It sees the first two episodes (each 500–700 ticks) and dies in the third.
    let first_two: u64 = eps[..2].iter().map(|e| soak::episode_ticks(e, RATE)).sum();
    let mut child = detector_process(&n.ep, &["--exit-after-samples", &(first_two + 100).to_string()]);
    std::thread::sleep(Duration::from_millis(500));
    let r = run(&eps, DetectorChoice::External, &["ext"], n);
    let _ = child.kill();
    let _ = child.wait();
    let s = &r.detectors["ext"];
    assert_eq!((s.scored_episodes, s.absent_episodes), (2, 3), "{s:?}");
    let injected: u64 = s.classes.values().map(|c| c.injected).sum();
    assert_eq!(injected, 2, "only the episodes it was there for are scored");
    let absent: f64 = eps[2..].iter().map(|e| soak::episode_ticks(e, RATE) as f64 / RATE).sum();
    assert!((s.absent_time_s - absent).abs() < 1e-9);
}

/// The long-run health bench's short version: a campaign of 24 episodes sampled after each, by
/// the health monitor listening to the rig's status. Every sample has memory, the loop's TET p99
/// and queue depths; the queues stay shallow (a lockstep soak never has more than a few messages
/// in flight), nothing is dropped, memory after the first quarter stays within 25% of its value
/// then (the bench holds it to 5% over hours), and the CSV and plot are written.
#[test]
fn a_soak_campaign_keeps_its_queues_shallow_and_drops_nothing_as_the_health_monitor_sees_it() {
    use flywheel_hil::soak::health::{self, HealthMonitor};
    // Episodes of about 0.3 s simulated: each spans a few of the rig's 0.1 s status windows.
    let text = format!(
        "seed = 5\nepisodes = 24\nfault_free_share = 0.25\n[start]\nstate = \"levitated\"\nspeed_rev_per_min = 40000.0\n\
         [timing]\nonset_window_s = [0.02, 0.04]\nrun_on_s = 0.25\n{MIX}"
    );
    let eps = Campaign::parse(&text, "test").unwrap().schedule();
    let n = net();
    let monitor =
        std::rc::Rc::new(std::cell::RefCell::new(HealthMonitor::start(&n.sessions[0], "soak").unwrap()));
    let m2 = monitor.clone();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig: soak::RigPlace::Here,
        detector: DetectorChoice::Reference,
        detector_wait: Duration::from_secs(10),
        expect: Vec::new(),
        until: None,
        lease: Default::default(),
        progress: Box::new(move |p: &soak::Progress| {
            let done = p.done;
            m2.borrow_mut().sample(done);
        }),
    };
    let r = soak::run(&p, &cfg, &eps, 7, n.sessions, opts).unwrap();
    let samples = monitor.borrow().samples.clone();
    assert_eq!(samples.len(), 24);
    assert_eq!(samples.last().unwrap().episodes, r.episodes);
    let ran: Vec<_> = samples.iter().filter(|s| s.tet_p99_us.is_finite()).collect();
    assert!(ran.len() >= 18, "most episodes saw a running window: {}", ran.len());
    assert!(ran.iter().all(|s| s.tet_p99_us > 0.0 && s.tet_p99_us < 1e6));
    assert!(samples.iter().all(|s| s.outbox_depth_max < 64 && s.answer_queue_depth_max < 16), "{samples:?}");
    assert!(samples.iter().all(|s| s.rss_mb > 0.0));
    let h = health::summarize(&samples);
    assert_eq!(h.dropped_outputs, 0);
    assert!(h.rss_max_departure_pct < 25.0, "{h:?}");
    let dir = tempfile::tempdir().unwrap();
    health::write(dir.path(), &samples).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("health.csv")).unwrap();
    assert_eq!(csv.lines().count(), 25, "a header and a row per sample");
    assert!(std::fs::metadata(dir.path().join("health.png")).unwrap().len() > 10_000);
}

/// A campaign driven against a rig that serves elsewhere (its own session here, as another
/// process or host would be) scores exactly as one that starts its rig itself: the same end
/// states bit for bit, the same scores. Each episode is a `reset_to` request either way.
#[test]
fn a_campaign_against_a_rig_serving_elsewhere_scores_the_same_bit_for_bit() {
    use flywheel_hil::transport::service::{self, ServiceOptions};
    let eps = small(11, 4, MIX, 0.25);
    let here = run(&eps, DetectorChoice::Reference, &[], net());
    let n = net();
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut o = ServiceOptions::new("elsewhere", LoopMode::Lockstep, cfg.tick_rate_hz);
    o.lockstep_timeout = Duration::from_secs(5);
    let [rig_s, s] = n.sessions;
    let h = service::start(p.clone(), cfg.clone(), &rig_s, o).unwrap();
    let opts = SoakOptions {
        mode: LoopMode::Lockstep,
        rig: soak::RigPlace::Remote(vec!["elsewhere".into()]),
        detector: DetectorChoice::Reference,
        detector_wait: Duration::from_secs(10),
        expect: Vec::new(),
        until: None,
        lease: Default::default(),
        progress: Box::new(|_| {}),
    };
    let there = soak::run(&p, &cfg, &eps, 7, [s.clone(), s], opts).unwrap();
    h.stop();
    h.join().unwrap();
    assert_eq!(here.digests, there.digests, "the same physics, bit for bit");
    assert_eq!(serde_json::to_value(&here.classes).unwrap(), serde_json::to_value(&there.classes).unwrap());
    assert_eq!(here.confusion, there.confusion);
    assert_eq!(here.false_alarms, there.false_alarms);
    assert_eq!(here.records["reference"], there.records["reference"], "the same alarms at the same ticks");
}
