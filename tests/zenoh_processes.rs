//! The rig and the reference controller as separate processes talking zenoh on loopback:
//! levitation in lockstep, and bit-identical final states from two runs. Bounded in time.

use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use flywheel_hil::transport::codec::Wire;
use zenoh::Wait;

/// Waits for `child` to exit within `limit` and returns its output; on timeout kills it and
/// `others`, then fails the test.
fn finish(mut child: Child, limit: Duration, others: &mut [&mut Child]) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            for o in others.iter_mut() {
                let _ = o.kill();
            }
            panic!("a child process did not finish within {} s", limit.as_secs());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// One cross-process run; returns the rig's JSON summary and its final-state bits.
fn run(dir: &std::path::Path, tag: &str) -> (serde_json::Value, String) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let state = dir.join(format!("state-{tag}.hex"));
    let rig = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args([
            "serve",
            "--mode",
            "lockstep",
            "--rig-id",
            "proc-rig",
            "--duration",
            "0.2",
            "--listen",
            &ep,
            "--state-out",
        ])
        .arg(&state)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The controller comes up late: the rig's first sample goes out before anyone listens and
    // must be sent again, and the run must not depend on when the controller arrived.
    std::thread::sleep(Duration::from_millis(400));
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_reference-controller"))
        .args(["--rig-id", "proc-rig", "--connect", &ep, "--duration", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let out = finish(rig, Duration::from_secs(90), &mut [&mut ctl]);
    let _ = ctl.kill();
    let _ = ctl.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    (json, std::fs::read_to_string(state).unwrap())
}

#[test]
fn reference_controller_levitates_the_rig_across_processes_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let (a, sa) = run(dir.path(), "a");
    eprintln!("{a}");
    assert_eq!(a["ticks"], 2000);
    // The first ticks may wait for the controller to connect; none may run without a command
    // once both are up, and the rotor must stay levitated.
    assert_eq!(a["missed_commands"], 0, "{a}");
    assert!(a["first_contact_s"].is_null(), "{a}");
    // ≈ 46 µm: the flywheel's unbalance through its hub; the catcher clearance is 254 µm.
    assert!(a["levitated_max_orbit_um"]["top"].as_f64().unwrap() < 75.0);
    let (_, sb) = run(dir.path(), "b");
    assert_eq!(sa, sb, "two cross-process lockstep runs end in the same state, bit for bit");
}

#[test]
fn killing_the_controller_trips_the_watchdog_and_a_new_one_takes_over() {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut rig = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args([
            "serve",
            "--mode",
            "lockstep",
            "--rig-id",
            "wd-rig",
            "--duration",
            "1.0",
            "--command-timeout",
            "0.001",
            "--on-controller-lost",
            "watchdog",
            "--controller-id",
            "c1",
            "--listen",
            &ep,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let controller = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_reference-controller"))
            .args(["--rig-id", "wd-rig", "--controller-id", "c1", "--connect", &ep, "--duration", "60"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    // The rig's events, heard as a client of the rig: the takeover waits for the touchdown in
    // simulated time, whatever the wall clock does.
    let session = {
        let mut c = flywheel_hil::transport::node::loopback_config(&[], std::slice::from_ref(&ep)).unwrap();
        c.insert_json5("mode", "\"client\"").unwrap();
        c.insert_json5("connect/timeout_ms", "30000").unwrap();
        flywheel_hil::transport::node::open(c).unwrap()
    };
    let keys = flywheel_hil::transport::keys::RigKeys::new("wd-rig").unwrap();
    let events = session
        .declare_subscriber(keys.event())
        .with(zenoh::handlers::FifoChannel::new(10_000))
        .wait()
        .unwrap();
    // The first controller dies after tick 3000 of 10000; from then on every tick waits out its
    // 1 ms timeout. The second comes up once the rotor has touched down.
    let mut first = controller(&["--exit-after-tick", "3000"]);
    let start = Instant::now();
    loop {
        let heard = events.recv_timeout(Duration::from_millis(50)).ok().flatten().and_then(|s| {
            flywheel_hil::transport::pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()).ok()
        });
        if heard.is_some_and(|e| e.kind == "first_contact") {
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = rig.kill();
            let _ = first.kill();
            panic!("no touchdown within 60 s of wall time after the controller died");
        }
    }
    assert!(first.try_wait().unwrap().is_some() || first.wait().is_ok(), "the first controller exited");
    let mut second = controller(&[]);
    let out = finish(rig, Duration::from_secs(90), &mut [&mut second]);
    let _ = second.kill();
    let _ = second.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{j}");
    assert!(j["missed_commands"].as_u64().unwrap() > 20, "the silence is seen: {j}");
    assert!(j["watchdog_events"].as_u64().unwrap() >= 1, "the watchdog fires: {j}");
    assert!(!j["first_contact_s"].is_null(), "amplifiers off: the rotor touches down: {j}");
    // The second controller answers up to the last tick.
    assert!(j["last_answered_tick"].as_u64().unwrap() + 5 >= j["ticks"].as_u64().unwrap(), "takeover: {j}");
}

/// Runs a binary to completion within 60 s; returns (success, stdout, stderr).
fn run_tool(exe: &str, args: &[&str]) -> (bool, String, String) {
    let c = Command::new(exe).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let o = finish(c, Duration::from_secs(60), &mut []);
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

#[test]
fn a_fault_from_the_injector_is_acknowledged_reaches_the_rig_and_shows_in_truth() {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let rig = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["serve", "--mode", "lockstep", "--rig-id", "inj-rig", "--duration", "2.0", "--listen", &ep])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_reference-controller"))
        .args(["--rig-id", "inj-rig", "--connect", &ep, "--duration", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Watch the truth from this process.
    let s = flywheel_hil::transport::node::open(
        flywheel_hil::transport::node::loopback_config(&[], std::slice::from_ref(&ep)).unwrap(),
    )
    .unwrap();
    use zenoh::Wait;
    let truth = s
        .declare_subscriber("flywheel/v1/inj-rig/truth")
        .with(zenoh::handlers::FifoChannel::new(100_000))
        .wait()
        .unwrap();
    let inj = env!("CARGO_BIN_EXE_fault-injector");
    let common = ["--rig-id", "inj-rig", "--connect", ep.as_str(), "--timeout", "20"];
    // A typo is named before anything is sent.
    let (ok, _, err) = run_tool(inj, &[&common[..], &["inject", "mb:sideways:trip"]].concat());
    assert!(!ok && err.contains("sideways"), "{err}");
    let (ok, out, err) =
        run_tool(inj, &[&common[..], &["inject", "side_load:bottom:y:150", "--at", "0.3"]].concat());
    assert!(ok, "{err}");
    assert!(out.contains("acknowledged: fault 1"), "{out}");
    assert!(out.contains("side_load"), "the table lists it: {out}");
    // It shows in the truth from its activation time on.
    let start = Instant::now();
    let mut active_at = None;
    while active_at.is_none() && start.elapsed() < Duration::from_secs(60) {
        if let Ok(Some(m)) = truth.recv_timeout(Duration::from_millis(200)) {
            use flywheel_hil::transport::codec::Wire;
            let g =
                flywheel_hil::transport::pb::GroundTruth::from_wire(m.payload().to_bytes().as_ref()).unwrap();
            if g.active_fault_ids.contains(&1) {
                active_at = Some(g.header.unwrap().sim_time_s);
            }
        }
    }
    let t = active_at.expect("the fault shows in the ground truth");
    assert!(t >= 0.3 - 1e-9, "not before its time: {t}");
    // Paused while the injector asks again: a lockstep rig may otherwise finish its second before
    // the injector's next session is up.
    let control = |a: flywheel_hil::transport::pb::rig_control::Action| {
        use flywheel_hil::transport::codec::Wire;
        let req = flywheel_hil::transport::pb::RigControl { action: Some(a), ..Default::default() }.to_wire();
        flywheel_hil::transport::node::ask(
            &s,
            "flywheel/v1/inj-rig/control",
            Some(req),
            Duration::from_secs(20),
        )
        .unwrap()
    };
    control(flywheel_hil::transport::pb::rig_control::Action::Pause(true));
    let (ok, out, _) = run_tool(inj, &[&common[..], &["list"]].concat());
    assert!(ok && out.contains("active"), "{out}");
    let (ok, _, err) = run_tool(inj, &[&common[..], &["clear", "7"]].concat());
    assert!(!ok && err.contains("no active or scheduled fault with id 7"), "{err}");
    control(flywheel_hil::transport::pb::rig_control::Action::Resume(true));
    let out = finish(rig, Duration::from_secs(90), &mut [&mut ctl]);
    let _ = ctl.kill();
    let _ = ctl.wait();
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["fault_requests"], 3, "inject, list, clear reached the rig: {j}");
}

#[test]
fn the_demo_writes_the_recording_the_indices_and_the_rig_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, out, err) = run_tool(
        env!("CARGO_BIN_EXE_flywheel-hil"),
        &["demo", "--duration", "0.1", "--fail-at", "0.04", "--out", dir.path().to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert!(out.contains("recording.mcap") && out.contains("pis.json"), "says where things are: {out}");
    let rig: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("rig.json")).unwrap()).unwrap();
    assert_eq!(rig["ticks"], 1000);
    assert_eq!(rig["mode"], "paced");
    assert_eq!(rig["valid"], true);
    assert_eq!(rig["late_commands"], 0, "paced: nothing is ever late");
    assert!(out.contains("verdict: levitated until the failure at 0.04 s"), "{out}");
    assert!(rig["first_contact_s"].as_f64().unwrap() > 0.04, "touched down after the failure: {rig}");
    // The rig issue's keys, plus the overruns.
    for k in [
        "levitated_max_orbit_um",
        "first_contact_s",
        "ticks",
        "tick_rate_hz",
        "tet_p50_us",
        "tet_p99_us",
        "tet_max_us",
        "overruns",
        "overruns_rig",
        "overruns_machine",
        "round_trip",
    ] {
        assert!(rig.get(k).is_some(), "rig.json lacks {k}");
    }
    assert_eq!(rig["bearing_failed_at_s"], 0.04);
    let pis: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("pis.json")).unwrap()).unwrap();
    assert!(pis["pis"]["peak_normal_force_n"].as_f64().unwrap() > 0.0, "the rotor dropped: {pis}");
    // The recording converts to CSV: a fast sample per tick that reached the recorder, truth too.
    let csv = dir.path().join("csv");
    let files = flywheel_hil::record::mcap_to_csv(&dir.path().join("recording.mcap"), &csv).unwrap();
    let rows = |name: &str| files.iter().find(|(p, _)| p.ends_with(name)).map(|(_, n)| *n).unwrap_or(0);
    assert!(rows("sample_fast.csv") > 500, "{files:?}");
    assert!(rows("truth.csv") > 50, "{files:?}");
    assert!(rows("event.csv") >= 2, "fault injected and activated: {files:?}");
    let head = std::fs::read_to_string(csv.join("sample_fast.csv")).unwrap();
    assert!(head.starts_with("log_time_ns,tick,sim_time_s,wall_time_unix_ns,probe_v_0"), "{}", &head[..80]);
    assert!(rows("command.csv") > 500, "the controller's commands are recorded: {files:?}");

    // The recording carries the display topics the shipped Foxglove layout shows, with the rig id
    // in each channel's metadata, so the layout opens it as it shows the live bridge.
    let bytes = std::fs::read(dir.path().join("recording.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let mut per_topic = std::collections::BTreeMap::<String, (String, u64)>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.metadata.get("rig_id").map(String::as_str), Some("demo"), "{}", m.channel.topic);
        let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        per_topic.entry(m.channel.topic.clone()).or_insert((schema, 0)).1 += 1;
    }
    assert!(!summary.channels.is_empty());
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tools/foxglove/flywheel-hil.json"))
            .unwrap(),
    )
    .unwrap();
    let text = layout["configById"].to_string();
    for (topic, ty) in flywheel_hil::view::display::all_topics() {
        let shown = text.contains(&format!("\"{topic}")) || text.contains(&format!("\"{topic}."));
        if !shown || topic == "/flywheel/alarm" {
            continue; // alarms come from detectors, of which the demo has none
        }
        let (schema, n) = per_topic
            .get(&topic)
            .unwrap_or_else(|| panic!("the layout shows {topic}; the recording lacks it"));
        assert_eq!(schema, ty, "{topic}");
        assert!(*n > 0, "{topic}");
    }
    let orbits = per_topic["/flywheel/display/orbit_bottom"].1;
    // 0.1 s at the recording's 200 Hz display rate (the recorder may join a few ms late).
    assert!((15..=21).contains(&orbits), "{orbits} orbit views");
}

/// The `foxglove-bridge` tool against a rig in another process, and `foxglove-bridge --check` as
/// the viewer: every process separate, as a user runs them.
#[test]
fn the_foxglove_bridge_tool_serves_a_rig_in_another_process() {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let ws = format!("127.0.0.1:{}", free_port());
    let mut rig = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["serve", "--mode", "lockstep", "--rig-id", "fg-proc", "--duration", "30", "--listen", &ep])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_reference-controller"))
        .args(["--rig-id", "fg-proc", "--connect", &ep, "--duration", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut bridge = Command::new(env!("CARGO_BIN_EXE_foxglove-bridge"))
        // A client of the rig's peer, which then routes the controller's commands to it too.
        .args(["--rig-id", "fg-proc", "--client", "--connect", &ep, "--foxglove", &ws, "--duration", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The viewer may come before the bridge listens: retry for a while.
    let start = Instant::now();
    let out = loop {
        let check = Command::new(env!("CARGO_BIN_EXE_foxglove-bridge"))
            // Listen until each counted topic has its count (bounded), never for a set time: how
            // fast a lockstep rig runs depends on what else the machine is doing.
            .args(["--check", &ws, "--check-seconds", "60"])
            .args(["--check-until", "/flywheel/sample/fast=101"])
            .args(["--check-until", "/flywheel/display/orbit_bottom=101"])
            .args(["--check-until", "/flywheel/command=101"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = finish(check, Duration::from_secs(90), &mut [&mut rig, &mut ctl, &mut bridge]);
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        if out.status.success() && text.contains("/flywheel/display/orbit_top") {
            break text;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no bridge answered: {text}");
        std::thread::sleep(Duration::from_millis(500));
    };
    for c in [&mut rig, &mut ctl, &mut bridge] {
        let _ = c.kill();
        let _ = c.wait();
    }
    assert!(out.contains("info rig_id: fg-proc"), "{out}");
    assert!(out.contains("services: /flywheel/control, /flywheel/fault"), "{out}");
    let count = |topic: &str| -> u64 {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("{topic} ")))
            .unwrap_or_else(|| panic!("{topic}: {out}"));
        line.split_whitespace().nth(2).unwrap().parse().unwrap()
    };
    // The display follows simulated time (200 Hz): 101 orbit views are half a simulated second.
    assert!(count("/flywheel/sample/fast") > 100, "{out}");
    assert!(count("/flywheel/display/orbit_bottom") > 100, "{out}");
    assert!(count("/flywheel/command") > 100, "the controller's commands reach the bridge: {out}");
}

/// A child whose stderr lines arrive on a channel as they are written.
struct Watched {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Watched {
    fn spawn(cmd: &mut Command) -> Self {
        let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for l in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        Self { child, lines, seen: Vec::new() }
    }

    /// Waits (bounded) for a stderr line containing `what`.
    fn said(&mut self, what: &str, limit: Duration) -> bool {
        let end = Instant::now() + limit;
        if self.seen.iter().any(|l| l.contains(what)) {
            return true;
        }
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let hit = l.contains(what);
                    self.seen.push(l);
                    if hit {
                        return true;
                    }
                }
                Err(_) => return false,
            }
        }
        false
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A client session of the participant listening on `ep`.
fn client_of(ep: &str) -> zenoh::Session {
    let mut c = flywheel_hil::transport::node::loopback_config(&[], &[ep.to_string()]).unwrap();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/timeout_ms", "30000").unwrap();
    flywheel_hil::transport::node::open(c).unwrap()
}

/// Waits (bounded) until the rig's status shows tick `tick` or later.
fn until_tick(s: &zenoh::Session, rig_id: &str, tick: u64) {
    let keys = flywheel_hil::transport::keys::RigKeys::new(rig_id).unwrap();
    let status = s.declare_subscriber(keys.status()).wait().unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end {
        if let Ok(Some(m)) = status.recv_timeout(Duration::from_millis(200)) {
            let st =
                flywheel_hil::transport::pb::RigStatus::from_wire(m.payload().to_bytes().as_ref()).unwrap();
            if st.header.is_some_and(|h| h.tick >= tick) {
                return;
            }
        }
    }
    panic!("rig `{rig_id}` never reached tick {tick} within 60 s");
}

/// A recorder killed with SIGKILL mid-write leaves every finished part whole (each opens with the
/// MCAP reader) and its last part readable up to the cut or reported truncated; the rig killed with
/// SIGKILL is noticed by its controller and a second recorder, which say so.
#[test]
fn a_killed_recorder_leaves_whole_parts_and_a_killed_rig_is_noticed_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut rig = Watched::spawn(Command::new(env!("CARGO_BIN_EXE_flywheel-hil")).args([
        "serve",
        "--mode",
        "lockstep",
        "--rig-id",
        "crash-rig",
        "--listen",
        &ep,
    ]));
    let mut ctl = Watched::spawn(Command::new(env!("CARGO_BIN_EXE_reference-controller")).args([
        "--rig-id",
        "crash-rig",
        "--connect",
        &ep,
    ]));
    let rec = |name: &str, extra: &[&str]| {
        Watched::spawn(
            Command::new(env!("CARGO_BIN_EXE_recorder"))
                .args(["--rig-id", "crash-rig", "--connect", &ep, "--client", "--out"])
                .arg(dir.path().join(name))
                .args(extra),
        )
    };
    let mut split = rec("split.mcap", &["--split-mb", "0.3"]);
    let mut whole = rec("whole.mcap", &[]);
    let watch = client_of(&ep);
    until_tick(&watch, "crash-rig", 500);
    // Parts fill at about 1 MB per simulated 0.1 s: wait for three finished ones.
    let part = |i: u32| dir.path().join(format!("split-{i:04}.mcap"));
    let end = Instant::now() + Duration::from_secs(60);
    while !part(3).exists() {
        assert!(Instant::now() < end, "the recorder never reached its fourth part");
        std::thread::sleep(Duration::from_millis(50));
    }
    split.child.kill().unwrap(); // SIGKILL
    split.child.wait().unwrap();
    let mut parts: Vec<_> = (0..).map(part).take_while(|p| p.exists()).collect();
    let last = parts.pop().unwrap();
    assert!(parts.len() >= 3, "{parts:?}");
    for p in &parts {
        let c = flywheel_hil::record::check_part(p).unwrap();
        assert!(c.complete && c.truncated.is_none() && c.messages > 0, "a finished part is whole: {c:?}");
    }
    let c = flywheel_hil::record::check_part(&last).unwrap();
    eprintln!("last part: {c:?}");
    assert!(c.complete || c.truncated.is_some(), "the last part is whole or said to be cut");
    // The tool says the same, and converts what the cut part holds.
    let mut args: Vec<String> = vec!["--check".into()];
    args.extend(parts.iter().chain([&last]).map(|p| p.display().to_string()));
    let (ok, out, err) =
        run_tool(env!("CARGO_BIN_EXE_recorder"), &args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{err}");
    assert_eq!(
        out.matches(": complete,").count() + out.matches(": truncated").count(),
        parts.len() + 1,
        "{out}"
    );
    assert!(out.matches(": complete,").count() >= parts.len(), "{out}");
    flywheel_hil::record::mcap_to_csv(&last, &dir.path().join("csv"))
        .expect("the cut part converts up to its cut");

    // The rig dies: its controller and the other recorder notice its token go.
    rig.child.kill().unwrap();
    rig.child.wait().unwrap();
    let gone = "rig `crash-rig` is gone";
    assert!(ctl.said(gone, Duration::from_secs(20)), "the controller said: {:?}", ctl.seen);
    assert!(whole.said(gone, Duration::from_secs(20)), "the recorder said: {:?}", whole.seen);
}

/// A controller killed with SIGKILL mid-run and started again under the same id: the lockstep rig
/// sees its liveliness token go, waits with simulated time standing still, arms again when the new
/// process answers, and runs to the end levitated, every tick on a command.
#[test]
fn a_controller_killed_and_restarted_under_the_same_id_is_armed_again() {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let rig = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["serve", "--mode", "lockstep", "--rig-id", "rearm-rig", "--duration", "0.6", "--listen", &ep])
        .args(["--controller-id", "c1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let controller = || {
        Watched::spawn(Command::new(env!("CARGO_BIN_EXE_reference-controller")).args([
            "--rig-id",
            "rearm-rig",
            "--controller-id",
            "c1",
            "--connect",
            &ep,
        ]))
    };
    let watch = client_of(&ep);
    let keys = flywheel_hil::transport::keys::RigKeys::new("rearm-rig").unwrap();
    let events = watch
        .declare_subscriber(keys.event())
        .with(zenoh::handlers::FifoChannel::new(10_000))
        .wait()
        .unwrap();
    let mut first = controller();
    until_tick(&watch, "rearm-rig", 2000);
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut second = controller();
    let out = finish(rig, Duration::from_secs(90), &mut [&mut second.child]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{j}");
    assert_eq!(j["ticks"], 6000);
    assert_eq!(j["armings"], 2, "armed at the start and again for the new process: {j}");
    assert_eq!(j["controller_absences"], 1, "{j}");
    assert!(j["controller_absent_s"].as_f64().unwrap() >= 0.4, "{j}");
    assert_eq!(j["missed_commands"], 0, "no tick ran without its answer: {j}");
    assert_eq!(j["watchdog_events"], 0, "{j}");
    assert!(j["first_contact_s"].is_null(), "levitated throughout: {j}");
    let kinds: Vec<String> = std::iter::from_fn(|| events.try_recv().ok().flatten())
        .filter_map(|s| {
            flywheel_hil::transport::pb::RigEvent::from_wire(s.payload().to_bytes().as_ref()).ok()
        })
        .map(|e| e.kind)
        .collect();
    let at =
        |k: &str| kinds.iter().position(|x| x == k).unwrap_or_else(|| panic!("no {k} event in {kinds:?}"));
    assert!(at("controller_lost") < at("controller_back"), "{kinds:?}");
    assert_eq!(kinds.iter().filter(|k| *k == "armed").count(), 2, "{kinds:?}");
    drop(first);
}
