//! Config cases: the bundled rig and valid variants load; each invalid variant is rejected with a
//! message naming the offending key. Variants are made from the bundled file by one textual
//! change each and loaded from disk, the same path a user's `--config` takes.

use flywheel_hil::config::{self, DEFAULT_CONFIG_TOML};

fn load_variant(find: &str, replace: &str) -> Result<flywheel_hil::rig_params::RigParams, String> {
    assert!(DEFAULT_CONFIG_TOML.contains(find), "test fixture out of date: `{find}` not in config/rig.toml");
    let text = DEFAULT_CONFIG_TOML.replacen(find, replace, 1);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).unwrap();
    config::load(Some(&path), &[]).map_err(|e| e.to_string())
}

#[test]
fn bundled_config_is_valid_and_has_every_table4_case() {
    let p = config::load(None, &[]).unwrap();
    let names: Vec<&str> = p.cases.keys().map(String::as_str).collect();
    for c in [
        "I-1", "I-2", "I-3", "I-4", "I-5", "II-1", "II-2", "II-3", "III-1", "III-2", "III-3", "III-4",
        "III-5", "III-6", "III-7", "IV-1", "IV-2", "IV-3", "IV-4", "IV-5",
    ] {
        assert!(names.contains(&c), "case {c} missing");
    }
    assert_eq!(names.len(), 23, "20 cases and Case II's three as-printed variants");
    // Table 4 values carried over: II-3's preload and III-7's viscosity.
    assert_eq!(p.cases["II-3"].preload_n, 355.86);
    // Case II as the paper's results read it (II-1 = I-3), and the row as printed beside it.
    let (i3, ii1, printed) = (&p.cases["I-3"], &p.cases["II-1"], &p.cases["II-1-as-printed"]);
    assert_eq!(
        (ii1.viscosity_cp_at_40c, ii1.side_load_n, ii1.preload_n),
        (i3.viscosity_cp_at_40c, 0.0, i3.preload_n)
    );
    assert_eq!((printed.viscosity_cp_at_40c, printed.side_load_n), (95.7, 444.82));
    assert_eq!(p.cases["II-3-as-printed"].preload_n, 355.86);
    // The sweep runs the 20 (the reading of Case II the results imply), the variants when named.
    let all = flywheel_hil::app::drop::select_cases(&p, "all").unwrap();
    assert_eq!(all.len(), 20);
    assert!(all.iter().all(|n| !n.ends_with("as-printed")), "{all:?}");
    assert_eq!(flywheel_hil::app::drop::select_cases(&p, "II").unwrap(), ["II-1", "II-2", "II-3"]);
    assert_eq!(
        flywheel_hil::app::drop::select_cases(&p, "II-2-as-printed,I-3").unwrap(),
        ["II-2-as-printed", "I-3"]
    );
    assert_eq!(p.cases["III-7"].viscosity_cp_at_40c, 194.9);
    let iv5 = config::with_case(&p, "IV-5", &[]).unwrap();
    assert_eq!((iv5.contact.mu_static, iv5.contact.mu_dynamic), (0.5, 0.3));
    assert_eq!(iv5.scenario.side_load_n, 444.82);
    assert!((iv5.sfd.viscosity_pa_s - 0.0305).abs() < 1e-15);
}

#[test]
fn valid_variants_load() {
    let p = load_variant("mass_kg = 26.71", "mass_kg = 30.0").unwrap();
    assert_eq!(p.flywheel.mass_kg, 30.0);
    // An integer where a float stands is accepted.
    let p = load_variant("duration_s = 0.5", "duration_s = 1").unwrap();
    assert_eq!(p.scenario.duration_s, 1.0);
}

#[test]
fn invalid_variants_name_the_key() {
    let cases = [
        ("mass_kg = 2.39", "mass_kg = -2.39", "rotor.mass_kg"),
        ("mu_dynamic = 0.2 ", "mu_dynamic = 0.5 ", "contact.mu_dynamic"),
        ("cutoff_eccentricity = 0.9", "cutoff_eccentricity = 1.5", "sfd.cutoff_eccentricity"),
        ("rtol = 1.0e-6", "rtol = 0.5", "integrator.rtol"),
        ("journal_radius_m = 8.246e-3", "journal_radius_m = 8.0e-3", "rotor.journal_radius_m"),
        ("[rotor]\n", "[rotor]\nmass_lb = 5.0\n", "mass_lb"),
        ("model = \"quasi_static\"", "model = \"detailed_typo\"", "detailed_typo"),
        (
            "inner_groove_curvature_ratio = 0.52",
            "inner_groove_curvature_ratio = 0.4",
            "bearing.geometry.inner_groove_curvature_ratio",
        ),
        ("balls_per_row = 16", "balls_per_row = -3", "balls_per_row"),
        ("exponent = 1.1111111111111112", "exponent = \"ten ninths\"", "exponent"),
        ("viscosity_cp_at_40c = 194.9", "viscosity_cp_at_40c = -1.0", "cases.III-7.viscosity_cp_at_40c"),
        ("[sfd]\n", "[sfd]\nlength_mm = 25\n", "length_mm"),
        ("method = \"kutta_merson4\"", "method = \"rk4\"", "rk4"),
        ("jacobian_max_age = 64", "jacobian_max_age = 0", "integrator.jacobian_max_age"),
        ("fixed_step_s = 0.0", "fixed_step_s = -1e-5", "integrator.fixed_step_s"),
        ("fixed_step_s = 0.0", "fixed_step_s = 1e-14", "integrator.fixed_step_s"),
        ("fe_refactor_criterion = \"min_film_relative\"", "fe_refactor_criterion = \"sideways\"", "sideways"),
        (
            "fe_update_velocity_fraction = 0.3",
            "fe_update_velocity_fraction = -0.3",
            "fe_update_velocity_fraction",
        ),
    ];
    for (find, replace, key) in cases {
        let e = load_variant(find, replace).expect_err(&format!("`{replace}` must be rejected"));
        assert!(e.contains(key), "error for `{replace}` does not name `{key}`: {e}");
    }
}

#[test]
fn missing_key_is_named() {
    let e = load_variant("whirl_window_s = 0.03\n", "").unwrap_err();
    assert!(e.contains("whirl_window_s"), "{e}");
}

#[test]
fn set_overrides_apply_and_bad_ones_are_named() {
    let p = config::load(None, &["contact.mu_static=0.45".into(), "flywheel.hub.kt_xx_n_per_m=3e7".into()])
        .unwrap();
    assert_eq!(p.contact.mu_static, 0.45);
    assert_eq!(p.flywheel.hub.kt_xx_n_per_m, 3e7);
    let bad = [
        ("rotor.mass_kgs=3", "mass_kgs"),
        ("nosuch.table=1", "nosuch"),
        ("rotor.mass_kg=heavy", "rotor.mass_kg"),
        ("rotor.mass_kg=-1", "rotor.mass_kg"),
        ("rotor=1", "rotor"),
        ("rotor.mass_kg", "rotor.mass_kg"),
    ];
    for (a, key) in bad {
        let e = config::load(None, &[a.to_string()]).expect_err(a).to_string();
        assert!(e.contains(key), "--set {a}: error does not name `{key}`: {e}");
    }
}

#[test]
fn set_wins_over_the_case_and_unknown_cases_are_listed() {
    let p = config::load(None, &[]).unwrap();
    let o = vec!["contact.mu_dynamic=0.25".to_string()];
    let c = config::with_case(&p, "I-1", &o).unwrap();
    assert_eq!(c.contact.mu_dynamic, 0.25);
    assert_eq!(c.contact.mu_static, 0.3);
    let e = config::with_case(&p, "V-1", &[]).unwrap_err().to_string();
    assert!(e.contains("V-1") && e.contains("I-3"), "{e}");
    // A case override that breaks a range check is still caught.
    let e = config::with_case(&p, "I-1", &["contact.mu_dynamic=0.35".to_string()]).unwrap_err().to_string();
    assert!(e.contains("contact.mu_dynamic"), "{e}");
}

#[test]
fn rig_table_is_validated_with_names() {
    let (_, cfg) = config::load_rig(None, &[]).unwrap();
    assert_eq!(cfg.tick_rate_hz, 10_000.0);
    for (set, key) in [
        ("rig.tick_rate_hz=100", "rig.tick_rate_hz"),
        ("rig.amb.radial.bias_current_a=-1", "bias_current_a"),
        ("rig.sensors.radial_probe.noise_rms_v=-1", "noise_rms_v"),
        ("rig.watchdog_timeout_s=0", "rig.watchdog_timeout_s"),
        ("rig.mode=\"warp\"", "warp"),
        ("rig.controller.max_control_current_a=0", "max_control_current_a"),
    ] {
        let e = config::load_rig(None, &[set.to_string()]).expect_err(set).to_string();
        assert!(e.contains(key), "--set {set}: {e}");
    }
}
