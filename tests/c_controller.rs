//! The C controller of `tools/c_controller` (libc, a socket and `proto/flywheel/v1/udp.h`),
//! built with the machine's `cc`, levitates the rotor of a rig served with `--link udp`; a power
//! loss injected over zenoh by the fault injector drops it while the controller runs. Without a
//! C compiler the test fails with the reason: it never passes by skipping.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod processes;
use processes::{free_port, wait_until, Killed};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn build_controller(dir: &Path) -> PathBuf {
    let exe = dir.join("pd_controller");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(Path::new(ROOT).join("proto/flywheel/v1"))
        .arg(Path::new(ROOT).join("tools/c_controller/pd_controller.c"))
        .args(["-lm", "-o"])
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("no C compiler `{cc}` to build the C controller: {e}"));
    assert!(out.status.success(), "{cc} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    exe
}

/// Serves a rig with `--link udp` in `mode`, schedules a power loss at 0.3 s over zenoh, runs
/// the C controller against it; returns the rig's report and the controller's summary.
fn run_c_controller(mode: &str, extra: &[&str]) -> (serde_json::Value, serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let exe = build_controller(dir.path());
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let (rig_port, ctl_port) = (free_udp_port(), free_udp_port());
    let out = dir.path().join("serve");
    let log = |name: &str| std::fs::File::create(dir.path().join(name)).unwrap();
    let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap_or_default();
    let mut rig = Killed(
        Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
            .args(["serve", "--mode", mode, "--link", "udp", "--rig-id", "udp-rig", "--controller-id", "c"])
            .args(["--duration", "0.6", "--listen", &ep])
            .args(extra)
            .arg(format!("--set=rig.udp.bind=\"127.0.0.1:{rig_port}\""))
            .arg(format!("--set=rig.udp.controller=\"127.0.0.1:{ctl_port}\""))
            .arg("--out")
            .arg(&out)
            .stdout(log("rig.out"))
            .stderr(log("rig.err"))
            .spawn()
            .unwrap(),
    );
    // The failure, scheduled over zenoh by the fault injector while the rig waits to arm.
    let inject = Command::new(env!("CARGO_BIN_EXE_fault-injector"))
        .args(["--rig-id", "udp-rig", "--connect", &ep, "inject", "mb:all:power_loss", "--at", "0.3"])
        .output()
        .unwrap();
    assert!(
        inject.status.success(),
        "fault-injector: {}\nrig:\n{}",
        String::from_utf8_lossy(&inject.stderr),
        read("rig.err")
    );
    let mut ctl = Killed(
        Command::new(&exe)
            .args(["--rig", &format!("127.0.0.1:{rig_port}"), "--listen", &ctl_port.to_string()])
            .args(["--rig-id", "udp-rig", "--controller-id", "c", "--idle-exit", "1"])
            .stdout(log("ctl.out"))
            .stderr(log("ctl.err"))
            .spawn()
            .unwrap(),
    );
    let rig_status = wait_until(&mut rig.0, Instant::now() + Duration::from_secs(120)).unwrap_or_else(|| {
        panic!("the rig did not end\n{}\ncontroller:\n{}", read("rig.err"), read("ctl.err"))
    });
    assert!(rig_status.success(), "the rig failed: {rig_status}\n{}\n{}", read("rig.err"), read("rig.out"));
    let ctl_status = wait_until(&mut ctl.0, Instant::now() + Duration::from_secs(30))
        .unwrap_or_else(|| panic!("the controller did not end\n{}", read("ctl.err")));
    assert!(ctl_status.success(), "the controller failed: {ctl_status}\n{}", read("ctl.err"));
    let said = read("rig.out");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("rig.json")).unwrap()).unwrap();
    let answered: serde_json::Value = serde_json::from_str(read("ctl.out").trim()).unwrap();
    (report, answered, said)
}

#[test]
fn the_c_controller_levitates_the_rig_over_udp_and_a_fault_over_zenoh_drops_it() {
    let (report, answered, said) = run_c_controller("lockstep", &[]);
    assert!(said.contains("verdict: levitated until the failure at 0.3"), "{said}");
    assert_eq!(report["ticks"].as_u64(), Some(6000), "{report}");
    assert_eq!(report["late_commands"].as_u64(), Some(0), "{report}");
    assert_eq!(report["armings"].as_u64(), Some(1), "{report}");
    let contact = report["first_contact_s"].as_f64().unwrap_or_else(|| panic!("no touchdown: {report}"));
    assert!(contact > 0.3, "{report}");
    assert!(answered["answered"].as_u64().unwrap() >= 5997, "{answered}");
    assert_eq!(answered["refused"].as_u64(), Some(0), "{answered}");
}

/// In real time the C controller keeps its own pace against the rig's wall clock. How many of
/// its answers come in time is this machine's (it stalls), so the rig is told to go on flagged
/// and the test holds what does not depend on the wall: every tick ran in real time, every due
/// command is accounted for (on time, waited for, or late), the controller answered and the
/// fault scheduled over zenoh failed the bearings at its time. What the run showed is printed.
#[test]
fn the_c_controller_drives_the_rig_in_real_time_over_udp() {
    let (report, answered, said) =
        run_c_controller("realtime", &["--set", "rig.overload.on_invalid=\"continue\""]);
    eprintln!("{said}\n{answered}");
    assert_eq!(report["ticks"].as_u64(), Some(6000), "{report}");
    assert_eq!(report["mode"].as_str(), Some("realtime"), "{report}");
    let n = |k: &str| report[k].as_u64().unwrap_or_else(|| panic!("no {k}: {report}"));
    assert_eq!(
        n("commands_due"),
        n("commands_on_time") + n("commands_waited") + n("late_commands"),
        "{report}"
    );
    assert!(n("commands_due") >= 5997, "{report}");
    assert!(answered["answered"].as_u64().unwrap() > 0, "{answered}");
    assert_eq!(answered["refused"].as_u64(), Some(0), "{answered}");
    assert_eq!(report["bearing_failed_at_s"].as_f64(), Some(0.3), "{report}");
}
