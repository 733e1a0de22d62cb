//! Two validation tiers for the drop simulator (STYLE.md, habit 9).
//!
//! - Golden master: case I-3's PIs with the bundled config, to 1e-6 relative. Any change to the
//!   physics or the integrator moves them; if the change is intended, regenerate with
//!   `UPDATE_GOLDEN=1 cargo test --release --test regression` and review the diff of
//!   `tests/data/golden/I-3.json` in the commit.
//! - Literature: the same run against the paper's published I-3 values
//!   (`../shared/paper/reference-case.md`), only for the PIs this model reproduces, at the
//!   tolerance that agreement supports. The PIs it does not reproduce (2, 5, 8, 14) are
//!   listed with their values in the README; they are not asserted here.

use flywheel_hil::app::drop::case_pis;
use flywheel_hil::config;

fn i3() -> serde_json::Value {
    let p = config::load(None, &[]).unwrap();
    serde_json::to_value(case_pis(&p, "I-3", None).unwrap()).unwrap()
}

#[test]
fn golden_master_case_i3() {
    let pis = i3();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/I-3.json");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&pis).unwrap() + "\n").unwrap();
        return;
    }
    let golden: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for (k, g) in golden.as_object().unwrap() {
        let (g, v) = (g.as_f64().unwrap(), pis[k].as_f64().unwrap());
        assert!((v - g).abs() <= 1e-6 * g.abs().max(1e-9), "{k}: {v} vs golden {g}");
    }
}

#[test]
fn literature_case_i3() {
    let pis = i3();
    let get = |k: &str| pis[k].as_f64().unwrap();
    // Paper (reference-case.md): PI 1 997.9 N, PI 3 0.1837 mm, PI 4 −1365 rev/min, PI 6 11,334 W.
    let close = |k: &str, paper: f64, tol: f64| {
        let v = get(k);
        assert!((v - paper).abs() <= tol * paper.abs(), "{k}: {v} vs paper {paper} (±{:.0}%)", tol * 100.0);
    };
    // Case I's unstated values were identified on PIs 1–4 of I-1…I-5 jointly (config/rig.toml
    // [flywheel.hub]); I-3's PI 1 sits at −18% there.
    close("peak_normal_force_n", 997.9, 0.25);
    close("min_mb_air_gap_mm", 0.1837, 0.20);
    close("max_rub_power_w", 11_334.0, 0.35);
    // The races' spin-up heat (½ I_b ω² per race, as far as the races reach their rolling speed):
    // rub heat, total heat and the inner race's rises of the paper's order; the ball's within a
    // factor 1.6 (the model gives ×0.66 of the paper's 29.3 °C; the bare rings would give 3% of
    // the heat).
    close("rub_heat_j", 1964.4, 0.25);
    close("total_heat_j", 2032.2, 0.25);
    close("dt_inner_race_c", 55.6, 0.30);
    close("dt_inner_lubricant_c", 37.9, 0.30);
    let b = get("dt_ball_c");
    assert!(b > 29.3 / 1.6 && b < 29.3 * 1.6, "dt_ball_c: {b} vs paper 29.3 (within a factor 1.6)");
    // A backward whirl at the end, of the paper's order: the model's bottom race is still slipping
    // at 0.5 s (35,900 of its 38,800 rev/min rolling speed), and the whirl with it (−3,170 rev/min
    // against the paper's −1365).
    let w = get("final_whirl_rev_per_min");
    assert!(w < 0.0, "final whirl must be backward, got {w}");
    assert!(w > -1365.0 * 3.0 && w < -1365.0 / 3.0, "final whirl {w} vs paper −1365 (within a factor 3)");
}
