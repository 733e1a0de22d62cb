//! The Python examples on a rig served over zenoh on loopback: the client
//! (tools/python_client.py) decodes live samples from the .proto files as they are, and the
//! controller (tools/python_controller.py) levitates the rotor with its own PD law from the
//! `describe` reply alone, fails the bearings and reports the drop. They need python3 and PyPI
//! (the pinned packages of tools/requirements.txt, in a venv under target/): where either is
//! missing the tests fail with the reason. They never pass by skipping.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

mod processes;
use processes::{free_port, wait_until, Killed};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Reads a pipe to its end on its own thread, so that a chatty child never blocks on it.
fn drain<R: Read + Send + 'static>(mut r: R) -> JoinHandle<String> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = r.read_to_end(&mut buf);
        String::from_utf8_lossy(&buf).into_owned()
    })
}

/// Runs a set-up step within `limit`; `Err` says why it could not be done.
fn step(what: &str, cmd: &mut Command, limit: Duration) -> Result<(), String> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    let (out, err) = (drain(child.stdout.take().unwrap()), drain(child.stderr.take().unwrap()));
    let mut child = Killed(child);
    match wait_until(&mut child.0, Instant::now() + limit) {
        // Not joined: a grandchild may still hold the pipes open.
        None => Err(format!("{what}: did not finish within {} s", limit.as_secs())),
        Some(s) if s.success() => Ok(()),
        Some(s) => {
            let all = out.join().unwrap_or_default() + &err.join().unwrap_or_default();
            let lines: Vec<&str> = all.lines().collect();
            Err(format!("{what}: {s}: {}", lines[lines.len().saturating_sub(5)..].join(" | ")))
        }
    }
}

/// The venv under target/python-venv with tools/requirements.txt installed: reused when it
/// was made from the same requirements and still imports them, else made anew. Set up once for
/// the tests of this binary, which run in parallel.
fn venv() -> Result<PathBuf, String> {
    static VENV: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    VENV.get_or_init(make_venv).clone()
}

fn make_venv() -> Result<PathBuf, String> {
    let dir = Path::new(ROOT).join("target/python-venv");
    let python = dir.join(if cfg!(windows) { "Scripts/python.exe" } else { "bin/python" });
    let reqs_path = Path::new(ROOT).join("tools/requirements.txt");
    let reqs = std::fs::read_to_string(&reqs_path).map_err(|e| format!("{}: {e}", reqs_path.display()))?;
    // Written only after a successful install, so a half-done install is never reused.
    let stamp = dir.join("requirements.installed");
    let imports = || {
        step(
            "importing the venv's packages",
            Command::new(&python)
                .args(["-c", "import zenoh, grpc_tools.protoc, google.protobuf, flywheel_hil"]),
            Duration::from_secs(60),
        )
    };
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(reqs.as_str()) && imports().is_ok() {
        return Ok(python);
    }
    step("python3 --version", Command::new("python3").arg("--version"), Duration::from_secs(30))?;
    step(
        "python3 -m venv",
        Command::new("python3").args(["-m", "venv", "--clear"]).arg(&dir),
        Duration::from_secs(120),
    )?;
    step(
        "pip install -r tools/requirements.txt",
        Command::new(&python)
            .args(["-m", "pip", "install", "--disable-pip-version-check", "-q", "-r"])
            .arg(&reqs_path),
        Duration::from_secs(300),
    )?;
    // The package as its source tree (editable), so the tests always run the repo's own.
    step(
        "pip install -e clients/python",
        Command::new(&python)
            .args(["-m", "pip", "install", "--disable-pip-version-check", "-q", "--no-deps", "-e"])
            .arg(Path::new(ROOT).join("clients/python")),
        Duration::from_secs(300),
    )?;
    std::fs::write(&stamp, &reqs).map_err(|e| format!("{}: {e}", stamp.display()))?;
    Ok(python)
}

#[test]
fn python_client_decodes_live_fast_samples() {
    let python = venv().unwrap_or_else(|reason| panic!("the Python set-up could not be done: {reason}"));
    let deadline = Instant::now() + Duration::from_secs(120);
    let logs = tempfile::tempdir().unwrap();
    let log = |name: &str| File::create(logs.path().join(name)).unwrap();
    let read_log = |name: &str| std::fs::read_to_string(logs.path().join(name)).unwrap_or_default();
    let ep = format!("tcp/127.0.0.1:{}", free_port());

    let _rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", "lockstep", "--rig-id", "py-rig", "--duration", "0.5", "--listen", &ep])
            .stdout(log("rig.out"))
            .stderr(log("rig.err"))
            .spawn()
            .unwrap(),
    );
    let mut client = Killed(
        Command::new(&python)
            .arg(Path::new(ROOT).join("tools/python_client.py"))
            .args(["--connect", &ep, "--rig-id", "py-rig", "--count", "20", "--json", "--timeout", "30"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let stdout = drain(client.0.stdout.take().unwrap());
    let (tx, lines) = mpsc::channel();
    let stderr = client.0.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // Once a controller answers, the 0.5 s run takes about a second of wall time: the client
    // must be subscribed before the controller starts, and says so with a "ready" line. (Lockstep
    // holds the rig at its first tick until then.) An early exit ends the wait too.
    let mut client_err = Vec::new();
    while let Ok(line) = lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        let ready = line.starts_with("ready");
        client_err.push(line);
        if ready {
            break;
        }
    }
    let _ctl = Killed(
        Command::new(env!("CARGO_BIN_EXE_reference-controller"))
            .args(["--rig-id", "py-rig", "--connect", &ep, "--duration", "60"])
            .stdout(Stdio::null())
            .stderr(log("ctl.err"))
            .spawn()
            .unwrap(),
    );
    let status = wait_until(&mut client.0, deadline);
    let diagnostics = |client_err: &[String]| {
        format!(
            "client stderr:\n{}\nrig stdout:\n{}\nrig stderr:\n{}\ncontroller stderr:\n{}",
            client_err.join("\n"),
            read_log("rig.out"),
            read_log("rig.err"),
            read_log("ctl.err")
        )
    };
    let Some(status) = status else {
        panic!("the client did not finish within 120 s\n{}", diagnostics(&client_err));
    };
    client_err.extend(lines.iter());
    let stdout = stdout.join().unwrap();
    eprintln!("{}", client_err.join("\n"));
    assert!(status.success(), "the client failed: {status}\n{}", diagnostics(&client_err));

    let samples: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not a JSON line ({e}): {l}")))
        .collect();
    assert_eq!(samples.len(), 20, "one JSON line per sample:\n{stdout}");
    let mut last_tick = 0;
    for s in &samples {
        let tick = s["tick"].as_u64().unwrap_or_else(|| panic!("no tick: {s}"));
        assert!(tick > last_tick, "ticks strictly increase: {tick} after {last_tick}");
        last_tick = tick;
        let probes = s["probe_v"].as_array().unwrap_or_else(|| panic!("no probe_v: {s}"));
        assert_eq!(probes.len(), 5, "five probes: {s}");
        for v in probes {
            // A NaN dropout arrives as null, which as_f64 refuses.
            let v = v.as_f64().unwrap_or_else(|| panic!("a probe voltage is not a finite number: {s}"));
            assert!(v.is_finite() && v.abs() < 10.0, "probe voltage within ±10 V: {s}");
        }
        let speed = s["speed_rev_per_min"].as_f64().unwrap_or_else(|| panic!("no finite speed: {s}"));
        assert!((speed - 40000.0).abs() <= 400.0, "speed within 1 % of 40000 rev/min: {s}");
    }
}

#[test]
fn python_controller_levitates_the_rig_fails_it_and_reports_the_drop_in_lockstep() {
    python_controller_drives_a_rig_served_in("lockstep");
}

#[test]
fn python_controller_levitates_the_rig_fails_it_and_reports_the_drop_paced() {
    python_controller_drives_a_rig_served_in("paced");
}

/// The example controller, written on the package alone, against `serve --mode MODE`.
fn python_controller_drives_a_rig_served_in(mode: &str) {
    let python = venv().unwrap_or_else(|reason| panic!("the Python set-up could not be done: {reason}"));
    let logs = tempfile::tempdir().unwrap();
    let log = |name: &str| File::create(logs.path().join(name)).unwrap();
    let read_log = |name: &str| std::fs::read_to_string(logs.path().join(name)).unwrap_or_default();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    // Lockstep and paced: the rig waits for each answer, so the Python loop's speed changes
    // nothing but the wall time.
    let out_dir = tempfile::tempdir().unwrap();
    let mut rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", mode, "--rig-id", "py-ctl", "--controller-id", "py"])
            .args(["--duration", "0.4", "--listen", &ep])
            .arg("--out")
            .arg(out_dir.path())
            .stdout(log("rig.out"))
            .stderr(log("rig.err"))
            .spawn()
            .unwrap(),
    );
    let mut ctl = Killed(
        Command::new(&python)
            .arg(Path::new(ROOT).join("tools/python_controller.py"))
            .args(["--connect", &ep, "--rig-id", "py-ctl", "--controller-id", "py"])
            .args(["--fail-at", "0.2", "--after", "0.15", "--timeout", "100"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let (out, err) = (drain(ctl.0.stdout.take().unwrap()), drain(ctl.0.stderr.take().unwrap()));
    let status = wait_until(&mut ctl.0, Instant::now() + Duration::from_secs(150));
    let Some(status) = status else {
        panic!("the controller did not finish within 150 s\nrig stderr:\n{}", read_log("rig.err"));
    };
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    eprintln!("{err}");
    assert!(status.success(), "the controller failed: {status}\n{err}\nrig stderr:\n{}", read_log("rig.err"));
    let line = out.lines().last().unwrap_or_else(|| panic!("no summary on stdout:\n{err}"));
    let s: serde_json::Value =
        serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
    eprintln!("{s}");
    // Levitated by the Python PD law: an orbit of micrometres, not the 254 µm clearance.
    let orbit = s["levitated_max_orbit_um"].as_f64().unwrap();
    assert!(orbit > 0.5 && orbit < 60.0, "{s}");
    let failed = s["failed_at_tick"].as_u64().unwrap();
    assert!(failed >= 2000, "{s}");
    let contact = s["first_contact"]["tick"].as_u64().unwrap_or_else(|| panic!("no touchdown: {s}"));
    assert!(contact > failed, "the touchdown follows the failure: {s}");
    let events: Vec<&str> = s["events"].as_array().unwrap().iter().map(|e| e.as_str().unwrap()).collect();
    for e in ["armed", "fault_injected", "fault_activated", "first_contact"] {
        assert!(events.contains(&e), "event {e} missing: {events:?}");
    }
    // The example answered to the end of the rig's run, so the rig ran it whole and ended well,
    // its report and events written, its verdict said.
    let last = s["last_tick"].as_u64().unwrap();
    assert!(last >= 4000 - 3, "answered every sample that drives a tick: {s}");
    let rig_status = wait_until(&mut rig.0, Instant::now() + Duration::from_secs(30))
        .unwrap_or_else(|| panic!("the rig did not end\n{}", read_log("rig.err")));
    assert!(rig_status.success(), "the rig failed: {rig_status}\n{}", read_log("rig.err"));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.path().join("rig.json")).unwrap()).unwrap();
    assert_eq!(report["ticks"].as_u64(), Some(4000), "{report}");
    assert_eq!(report["armings"].as_u64(), Some(1), "one arming: the controller never left");
    assert_eq!(report["mode"].as_str(), Some(mode), "{report}");
    let events: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.path().join("events.json")).unwrap()).unwrap();
    assert!(events.as_array().unwrap().iter().any(|e| e["event"] == "first_contact"), "{events}");
    let said = read_log("rig.out");
    assert!(said.contains("verdict: levitated until the failure at"), "{said}");
}

/// ISO 14839-3 through the network: `flywheel-hil sensitivity` excites a rig served in lockstep
/// and driven by the Python example controller, grades the loop, and (the example runs the
/// reference controller's law with its gains) agrees with the linear model's prediction within
/// 1 dB; the rotor stays levitated and both sides end well.
#[test]
fn the_sensitivity_test_grades_the_python_controller_through_the_network() {
    let python = venv().unwrap_or_else(|reason| panic!("the Python set-up could not be done: {reason}"));
    let logs = tempfile::tempdir().unwrap();
    let log = |name: &str| File::create(logs.path().join(name)).unwrap();
    let read_log = |name: &str| std::fs::read_to_string(logs.path().join(name)).unwrap_or_default();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", "lockstep", "--rig-id", "py-sens", "--controller-id", "py"])
            .args(["--duration", "6", "--listen", &ep])
            .stdout(log("rig.out"))
            .stderr(log("rig.err"))
            .spawn()
            .unwrap(),
    );
    let mut ctl = Killed(
        Command::new(&python)
            .arg(Path::new(ROOT).join("tools/python_controller.py"))
            .args([
                "--connect",
                &ep,
                "--rig-id",
                "py-sens",
                "--controller-id",
                "py",
                "--no-fault",
                "--timeout",
                "300",
            ])
            .stdin(Stdio::null())
            .stdout(log("ctl.out"))
            .stderr(log("ctl.err"))
            .spawn()
            .unwrap(),
    );
    let out = tempfile::tempdir().unwrap();
    let sens = Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
        .args(["sensitivity", "--rig-id", "py-sens", "--connect", &ep, "--axes", "top_x"])
        .args(["--from", "20", "--to", "1000", "--points", "5", "--predict-reference", "--timeout", "240"])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&sens.stdout).into_owned();
    assert!(
        sens.status.success(),
        "sensitivity failed: {}\n{said}\n{}\nrig:\n{}\ncontroller:\n{}",
        sens.status,
        String::from_utf8_lossy(&sens.stderr),
        read_log("rig.err"),
        read_log("ctl.err")
    );
    eprintln!("{said}");
    assert!(said.contains("controller `py`") && said.contains("zone"), "{said}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("sensitivity.json")).unwrap()).unwrap();
    let axis = &doc["axes"][0];
    assert_eq!(axis["axis"], "top_x");
    assert_eq!(axis["points"].as_array().unwrap().len(), 5);
    let worst = axis["largest_difference_db"].as_f64().unwrap();
    assert!(worst < 1.0, "measured against the linear model: {worst} dB\n{doc}");
    let status = wait_until(&mut ctl.0, Instant::now() + Duration::from_secs(240))
        .unwrap_or_else(|| panic!("the controller did not end\n{}", read_log("ctl.err")));
    assert!(status.success(), "the controller failed: {status}\n{}", read_log("ctl.err"));
    let rig_status = wait_until(&mut rig.0, Instant::now() + Duration::from_secs(60))
        .unwrap_or_else(|| panic!("the rig did not end\n{}", read_log("rig.err")));
    assert!(rig_status.success(), "the rig failed: {rig_status}\n{}", read_log("rig.err"));
}

/// A client that asks for the description before the rig is up gets it once the rig comes
/// (zenoh ends a query no queryable matches at once; the package asks again until its timeout).
#[test]
fn describe_asked_before_the_rig_starts_is_answered_when_it_comes() {
    let python = venv().unwrap_or_else(|reason| panic!("the Python set-up could not be done: {reason}"));
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let script = format!(
        "from flywheel_hil import RigClient\n\
         with RigClient(['{ep}'], 'early') as c:\n    print(c.describe(60).rig_id, flush=True)\n"
    );
    let mut client = Killed(
        Command::new(&python)
            .args(["-c", &script])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let (out, err) = (drain(client.0.stdout.take().unwrap()), drain(client.0.stderr.take().unwrap()));
    // The client is up and asking before the rig exists.
    std::thread::sleep(Duration::from_secs(2));
    assert!(client.0.try_wait().unwrap().is_none(), "the client gave up before the rig came");
    let mut rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", "free", "--rig-id", "early", "--duration", "30", "--listen", &ep])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let status = wait_until(&mut client.0, Instant::now() + Duration::from_secs(60));
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{err}");
    assert_eq!(out.trim(), "early", "{err}");
    let _ = rig.0.kill();
}

/// The Python package's message classes come from the descriptor set it ships: the same bytes
/// `describe` carries. Regenerate with `cargo run --release -- contract --out
/// clients/python/flywheel_hil/contract.fds` after a change to `proto/`.
#[test]
fn the_python_package_ships_the_contract_the_rig_describes() {
    let shipped = std::fs::read(Path::new(ROOT).join("clients/python/flywheel_hil/contract.fds")).unwrap();
    assert!(
        shipped == flywheel_hil::transport::FILE_DESCRIPTOR_SET,
        "clients/python/flywheel_hil/contract.fds is not this build's contract: run `cargo run --release -- contract --out clients/python/flywheel_hil/contract.fds`"
    );
}

/// The controller of the guide's "From Python" section, run as the guide prints it, with the
/// package alone: it holds the rotor levitated through a whole lockstep run.
#[test]
fn the_guide_s_python_controller_levitates_the_rig() {
    let python = venv().unwrap_or_else(|reason| panic!("the Python set-up could not be done: {reason}"));
    let guide = std::fs::read_to_string(Path::new(ROOT).join("docs/controller-guide.md")).unwrap();
    let section = &guide[guide.find("## From Python").expect("the guide's Python section")..];
    let start = section.find("```python\n").expect("its code block") + "```python\n".len();
    let code = &section[start..start + section[start..].find("```").unwrap()];
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("guide_controller.py");
    std::fs::write(&script, code).unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let out_dir = dir.path().join("out");
    let mut rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", "lockstep", "--rig-id", "guide", "--controller-id", "py"])
            .args(["--duration", "0.3", "--listen", &ep])
            .arg("--out")
            .arg(&out_dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let rig_err = drain(rig.0.stderr.take().unwrap());
    let mut ctl = Killed(
        Command::new(&python)
            .arg(&script)
            .args([&ep, "guide"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let ctl_err = drain(ctl.0.stderr.take().unwrap());
    let status = wait_until(&mut ctl.0, Instant::now() + Duration::from_secs(120));
    let rig_status = wait_until(&mut rig.0, Instant::now() + Duration::from_secs(30));
    drop((ctl, rig));
    let (ctl_err, rig_err) = (ctl_err.join().unwrap(), rig_err.join().unwrap());
    assert!(
        status.is_some_and(|s| s.success()),
        "the guide's controller: {status:?}\n{ctl_err}\nrig:\n{rig_err}"
    );
    assert!(rig_status.is_some_and(|s| s.success()), "the rig: {rig_status:?}\n{rig_err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("rig.json")).unwrap()).unwrap();
    assert_eq!(report["ticks"].as_u64(), Some(3000), "{report}");
    assert!(report["first_contact_s"].is_null(), "the rotor touched down: {report}");
    let orbit = report["levitated_max_orbit_um"]["top"].as_f64().unwrap();
    assert!(orbit > 0.1 && orbit < 75.0, "levitated, not resting: {orbit} µm");
}
