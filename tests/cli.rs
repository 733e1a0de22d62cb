//! The command line end to end: files written, their shape, and clear errors on bad input.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flywheel-hil"))
}

#[test]
fn drop_writes_pis_timeseries_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("I-3");
    let st = bin().args(["drop", "--case", "I-3", "--duration", "0.02", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let pis: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("pis.json")).unwrap()).unwrap();
    assert_eq!(pis["case"], "I-3");
    assert!((pis["simulated_time_s"].as_f64().unwrap() - 0.02).abs() < 1e-12);
    assert!(pis["wall_time_s"].as_f64().unwrap() > 0.0);
    let keys: Vec<&str> = pis["pis"].as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "peak_normal_force_n",
            "peak_impulse_n_s",
            "min_mb_air_gap_mm",
            "final_whirl_rev_per_min",
            "max_drag_power_w",
            "max_rub_power_w",
            "max_total_power_w",
            "drag_heat_j",
            "rub_heat_j",
            "total_heat_j",
            "dt_inner_race_c",
            "dt_inner_lubricant_c",
            "dt_ball_c",
            "dt_outer_lubricant_c"
        ],
        "the 14 PIs in the paper's order"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    // Header + one row per 4e-5 s output interval, t = 0 included.
    assert_eq!(csv.lines().count(), 1 + 501);
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("t_s,rotor_speed_rev_per_min"));
    assert!(header.ends_with("temp_bottom_T_sf_c,temp_bottom_T_h_c"), "every node temperature: {header}");
    assert_eq!(header.split(',').count(), csv.lines().nth(1).unwrap().split(',').count());
    for png in ["orbits.png", "contact_force.png", "speeds.png", "whirl.png", "temperatures.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{png} is a PNG");
        assert!(bytes.len() > 10_000, "{png} has content");
    }
}

#[test]
fn sweep_writes_summary_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let st = bin()
        .args(["sweep", "--cases", "I-1,I-5", "--jobs", "2", "--duration", "0.01", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap()).unwrap();
    let cases = s["cases"].as_object().unwrap();
    assert_eq!(cases.len(), 2);
    assert!(cases["I-1"]["pis"]["peak_normal_force_n"].is_number());
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.starts_with("| PI | I-1 | I-5 |"), "{md}");
    assert_eq!(md.lines().count(), 2 + 14);
}

#[test]
fn whirl_map_writes_every_cell_and_marks_the_table4_cases() {
    let dir = tempfile::tempdir().unwrap();
    let st = bin()
        .args(["whirl-map", "--mu", "0.1:0.2:2", "--viscosity-cp", "8.7:30.5:2", "--duration", "0.01"])
        .args(["--jobs", "2", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("whirl-map.json")).unwrap()).unwrap();
    let cells = m["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    // Row-major by μd, then viscosity; μs = μd + 0.2.
    let at = |k: usize, key: &str| cells[k][key].as_f64().unwrap();
    assert_eq!((at(0, "mu_dynamic"), at(0, "viscosity_cp")), (0.1, 8.7));
    assert_eq!((at(1, "mu_dynamic"), at(1, "viscosity_cp")), (0.1, 30.5));
    assert_eq!((at(3, "mu_dynamic"), at(3, "mu_static")), (0.2, 0.2 + 0.2));
    assert!(cells.iter().all(|c| c["peak_normal_force_n"].as_f64().unwrap() >= 0.0));
    // I-3's preload and side load: Cases I, II-1 and III are on the map, IV (side load) is not.
    let on: Vec<&str> =
        m["table4_on_map"].as_array().unwrap().iter().map(|c| c["case"].as_str().unwrap()).collect();
    assert!(on.contains(&"I-3") && on.contains(&"III-1") && on.contains(&"II-1"), "{on:?}");
    let off: Vec<&str> =
        m["table4_off_map"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert!(off.contains(&"IV-3") && off.contains(&"II-2") && !off.contains(&"I-3"), "{off:?}");
    let png = std::fs::metadata(dir.path().join("whirl-map.png")).unwrap();
    assert!(png.len() > 10_000, "the heat map image is {} bytes", png.len());
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (vec!["drop", "--case", "V-9"], "unknown case `V-9`"),
        (vec!["drop", "--set", "rotor.mass_kgs=3"], "mass_kgs"),
        (vec!["drop", "--set", "sfd.viscosity_pa_s=-1"], "sfd.viscosity_pa_s"),
        (vec!["drop", "--duration=-1"], "--duration"),
        (vec!["sweep", "--cases", "I-1,IX-2"], "IX-2"),
        (vec!["whirl-map", "--mu", "0.5:0.1:3"], "--mu `0.5:0.1:3`: start 0.5 is above stop 0.1"),
        (vec!["whirl-map", "--viscosity-cp", "5:100"], "--viscosity-cp `5:100`: expected start:stop:count"),
        (vec!["whirl-map", "--case", "V-9"], "unknown case `V-9`"),
        (vec!["demo", "--foxglove", "nonsense"], "--foxglove nonsense: expected HOST:PORT"),
        (vec!["demo", "--foxglove", "127.0.0.1:99999"], "port `99999`"),
        (vec!["demo", "--foxglove", "--display-hz", "0"], "display rate 0 Hz"),
        (vec!["demo", "--foxglove", "--trail", "0"], "orbit trail of 0 samples"),
        // Injection from the view is open to whoever reaches the port: off loopback it needs a
        // second flag, and the error names both.
        (vec!["demo", "--foxglove", "0.0.0.0:8765", "--allow-inject"], "--allow-remote-inject"),
        (vec!["demo", "--foxglove", "192.168.1.20:8765", "--allow-inject"], "not a loopback address"),
    ] {
        let o = bin().args(&args).arg("--out").arg(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` does not mention `{needle}`");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn bearing_prints_json_table_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("k.png");
    let o = bin()
        .args(["bearing", "--preload", "88.96,355.86", "--speed", "0,40000", "--json", "--plot"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    let keys: Vec<&str> = rows[0].as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "preload_n",
            "speed_rev_per_min",
            "radial_stiffness_n_per_m",
            "axial_stiffness_n_per_m",
            "contact_angle_inner_deg",
            "contact_angle_outer_deg"
        ]
    );
    // Stiffness falls with speed at the light preload and rises with preload.
    let k = |i: usize| rows[i]["radial_stiffness_n_per_m"].as_f64().unwrap();
    assert!(k(1) < k(0) && k(2) > k(0));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let o = bin().args(["bearing", "--speed", "0,fast"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--speed: `fast` is not a number"));
}

#[test]
fn sfd_reports_forces_and_plots_fig5() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("fig5.png");
    let o = bin()
        .args(["sfd", "--viscosity-cp", "30.5", "--eccentricity", "0.5", "--whirl-hz", "100", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys, ["radial_force_n", "tangential_force_n", "power_loss_w", "cavitated_fraction"]);
    // A damper opposes the whirl and dissipates.
    assert!(v["tangential_force_n"].as_f64().unwrap() < 0.0);
    assert!(v["power_loss_w"].as_f64().unwrap() > 0.0);
    // Reversing the whirl mirrors the orbit: the same forces in the whirl frame.
    let o2 = bin().args(["sfd", "--whirl-hz", "-100", "--json"]).output().unwrap();
    let v2: serde_json::Value = serde_json::from_slice(&o2.stdout).unwrap();
    for k in ["radial_force_n", "tangential_force_n"] {
        let (a, b) = (v[k].as_f64().unwrap(), v2[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-6 * a.abs(), "{k}: {a} vs {b}");
    }
    let o = bin()
        .args(["sfd", "--eccentricity", "0.3", "--offset-x-mm", "0.03", "--plot"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let o = bin().args(["sfd", "--eccentricity", "1.2"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--eccentricity"));
    let o = bin().args(["sfd", "--mesh", "32by10"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--mesh"));
}

#[test]
fn rig_run_writes_truth_events_summary_and_the_drop() {
    let dir = tempfile::tempdir().unwrap();
    let o = bin()
        .args([
            "rig",
            "--duration",
            "0.08",
            "--fail-at",
            "0.03",
            "--fault",
            "sensor:probe.top_x:offset=0.1@0.01",
            "--seed",
            "3",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rig: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("rig.json")).unwrap()).unwrap();
    for k in [
        "levitated_max_orbit_um",
        "first_contact_s",
        "ticks",
        "tick_rate_hz",
        "tet_p50_us",
        "tet_p99_us",
        "tet_max_us",
    ] {
        assert!(rig.get(k).is_some(), "rig.json lacks {k}");
    }
    assert_eq!(rig["ticks"], 800);
    // ≈ 46 µm: the flywheel's unbalance through its hub (config/rig.toml [flywheel.hub]), well inside
    // the 254 µm catcher clearance.
    assert!(rig["levitated_max_orbit_um"]["top"].as_f64().unwrap() < 75.0);
    let first = rig["first_contact_s"].as_f64().unwrap();
    assert!(first > 0.03 && first < 0.045, "first contact {first}");
    let events: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("events.json")).unwrap()).unwrap();
    let kinds: Vec<&str> = events.as_array().unwrap().iter().map(|e| e["event"].as_str().unwrap()).collect();
    for k in ["fault_injected", "fault_activated", "first_contact", "motor_tripped"] {
        assert!(kinds.contains(&k), "events lack {k}: {kinds:?}");
    }
    let csv = std::fs::read_to_string(dir.path().join("ground_truth.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 80, "1 kHz ground truth");
    assert!(csv.lines().next().unwrap().contains("probe_true_um_0"));
    assert!(
        dir.path().join("pis.json").exists() && dir.path().join("orbits.png").exists(),
        "a drop happened"
    );
    let o = bin()
        .args(["rig", "--duration", "0.01", "--fault", "mb:sideways:trip", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown bearing `sideways`"));
    // An excitation the tick rate cannot carry is refused before the run, naming the limit.
    let o = bin()
        .args(["rig", "--duration", "0.01", "--fault", "excite:top_x:6000:5e-6", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("Nyquist frequency 5000 Hz"));
}

#[test]
fn modes_that_cannot_do_the_job_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    // A soak in free mode would score drops the rig's own late commands caused.
    let st =
        bin().args(["soak", "--mode", "free", "--episodes", "2", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("--mode free") && err.contains("lockstep"), "{err}");
    // The demo runs paced or in real time.
    let st = bin().args(["demo", "--mode", "lockstep", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("paced or realtime"));
    // A delay outside the contract is named.
    let st = bin()
        .args(["rig", "--duration", "0.01", "--set", "rig.command_delay_ticks=0", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("rig.command_delay_ticks = 0"));
    let st = bin()
        .args(["rig", "--duration", "0.01", "--set", "rig.command_wait_s=1e-3", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("rig.command_wait_s"));
}

/// `frame` draws the frame picture from the description of the rig the config gives, and a bad
/// config is a clear error, not a picture of something else.
#[test]
fn frame_draws_the_described_rig_and_refuses_a_bad_config() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("frame.png");
    let st = bin().args(["frame", "--out"]).arg(&png).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // IHDR: width and height, big-endian, at bytes 16..24.
    let dim = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!((dim(16), dim(20)), (1000, 1060));
    let bad = bin().args(["frame", "--set", "rotor.top_mb_offset_m=-1", "--out"]).arg(&png).output().unwrap();
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("top_mb_offset_m"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

/// `linearize` writes the plant (its matrices the sizes its names say, the reference loop
/// stable) and the Campbell picture; a speed it cannot use is a clear error.
#[test]
fn linearize_writes_the_plant_and_its_campbell_diagram() {
    let dir = tempfile::tempdir().unwrap();
    let st = bin().args(["linearize", "--speed", "40000", "--out"]).arg(dir.path()).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(text.contains("3 unstable roots") && text.contains("(stable)"), "{text}");
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plant.json")).unwrap()).unwrap();
    let c = &doc["continuous"];
    let n = c["states"].as_array().unwrap().len();
    assert_eq!(n, 35);
    assert_eq!(c["a"].as_array().unwrap().len(), n);
    assert!(c["a"].as_array().unwrap().iter().all(|r| r.as_array().unwrap().len() == n));
    assert_eq!(c["b"][0].as_array().unwrap().len(), 5);
    assert_eq!(c["outputs"][0], "probe.top_x");
    let d = &doc["discrete"];
    assert_eq!(d["delay_ticks"], 3);
    assert_eq!(d["a"].as_array().unwrap().len(), 45);
    assert_eq!(doc["reference_controller"]["stable"], true);
    let axial = &doc["operating_point"][4];
    assert_eq!(axial["axis"], "axial");
    assert!(axial["control_current_a"].as_f64().unwrap() < -1.0, "the weight is carried: {axial}");
    let png = std::fs::read(dir.path().join("campbell.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let bad = bin().args(["linearize", "--speed", "-5", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("speed -5"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}

/// `tools/case_i_search.py`: each drop's JSON carries the PIs of Case I's five rows, and its band
/// uses are those PIs against the paper's values (1 at a band's edge); `--front` reads them back.
#[test]
fn case_i_search_scores_drops_against_the_papers_bands() {
    let dir = tempfile::tempdir().unwrap();
    let tool = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/case_i_search.py");
    let out = Command::new("python3")
        .args([tool, "--drops", "2", "--seed", "5", "--bin", env!("CARGO_BIN_EXE_flywheel-hil")])
        .output()
        .expect("python3 runs the Case I search");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let drops: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(drops.len(), 2);
    for d in &drops {
        let pis = &d["pis"];
        for case in ["I-1", "I-2", "I-3", "I-4", "I-5"] {
            assert!(pis[case]["peak_normal_force_n"].as_f64().unwrap() > 0.0, "{case}");
        }
        let b = &d["bands"];
        let pi2 = pis["I-3"]["peak_impulse_n_s"].as_f64().unwrap();
        let want = (pi2 / 160.8 - 1.0).abs() / 0.25;
        assert!((b["I-3 peak_impulse_n_s"].as_f64().unwrap() - want).abs() < 1e-12);
        let gap = pis["I-1"]["min_mb_air_gap_mm"].as_f64().unwrap();
        assert!((b["I-1 PI3"].as_f64().unwrap() - (gap - 0.1904).abs() / 0.03).abs() < 1e-12);
        let tb = pis["I-3"]["dt_ball_c"].as_f64().unwrap();
        assert!((b["I-3 dt_ball_c"].as_f64().unwrap() - (tb / 29.3).ln().abs() / 1.5f64.ln()).abs() < 1e-12);
    }
    let path = dir.path().join("drops.jsonl");
    std::fs::write(&path, &text).unwrap();
    let front = Command::new("python3").args([tool, "--front"]).arg(&path).output().unwrap();
    assert!(front.status.success());
    assert!(String::from_utf8_lossy(&front.stdout).starts_with("2 drops, "));
}
