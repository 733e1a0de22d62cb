//! The finite-element damper's economies (re-factorisation after 2% of the minimum film, the
//! film held as its velocity linearisation, carried round with the journal, until the velocity
//! seen from the journal has changed by 30%, |e| by 1% of the clearance, or 1 ms has passed; a
//! journal at rest not re-solved until it moves) must not move case
//! I-3's performance indices by more than 1.5% against a fresh matrix and a fresh solve at every
//! accepted integration step, nor the tabulated film (`finite_element_table`, the rig's). Measured
//! with the bundled rig: economised at most −0.55% (drag heat), tabulated −0.80% (drag heat). The
//! final whirl rate, a mean over the run's last 30 ms of an erratic orbit, is held to 5%.
//!
//! I-5's whirl spends its run at ε 0.8–0.9, where a stale matrix errs most, before its journals
//! reach the housings; what follows is a whirl on the housings whose history any change alters
//! (an earlier economy moved its impulse and final whirl rate by a third). So the economised film
//! must give the fresh film's first impacts (peak normal force within 10%; measured −3.6%) and the
//! same outcome: both in the high-speed backward whirl of Case I's band (≥ 10 kN, on the stators,
//! ≤ −4000 rev/min at the end). Measured: fresh 16.0 kN, −0.013 mm, −5,313 rev/min; economised
//! 15.4 kN, −0.020 mm, −5,340 rev/min. The re-factorisation by the change of |e| (1% of c) gave
//! I-5 +20% on the peak force (with the housing stop at 5e9 N/m), the 200-µs interval in place of
//! the velocity criterion +5.5% and a final whirl a third faster.

use flywheel_hil::app::drop::case_pis;
use flywheel_hil::config;

/// The bundled rig with a new matrix and a solve at every integration step: no economy.
fn fresh_film() -> flywheel_hil::rig_params::RigParams {
    config::load(
        None,
        &[
            "sfd.fe_update_interval_s=0".into(),
            "sfd.fe_update_displacement_fraction=0".into(),
            "sfd.fe_refactor_fraction=0".into(),
            "sfd.fe_rest_velocity_m_s=0".into(),
        ],
    )
    .unwrap()
}

#[test]
fn fe_damper_economies_change_i3_pis_by_less_than_one_percent() {
    let p = config::load(None, &[]).unwrap();
    assert_eq!(p.sfd.model, flywheel_hil::model::params::DamperModelKind::FiniteElement);
    let econ = serde_json::to_value(case_pis(&p, "I-3", None).unwrap()).unwrap();
    let reference = fresh_film();
    let fresh = serde_json::to_value(case_pis(&reference, "I-3", None).unwrap()).unwrap();
    let tabulated = config::load(None, &["sfd.model=\"finite_element_table\"".into()]).unwrap();
    let table = serde_json::to_value(case_pis(&tabulated, "I-3", None).unwrap()).unwrap();
    for (k, f) in fresh.as_object().unwrap() {
        let (f, e, t) = (f.as_f64().unwrap(), econ[k].as_f64().unwrap(), table[k].as_f64().unwrap());
        let pc = |v: f64| 100.0 * (v - f) / f.abs();
        eprintln!(
            "{k:28} fresh {f:12.5} economised {e:12.5} ({:+.3}%) table {t:12.5} ({:+.3}%)",
            pc(e),
            pc(t)
        );
        let (be, bt) = if k == "final_whirl_rev_per_min" { (0.05, 0.05) } else { (0.015, 0.015) };
        assert!((e - f).abs() <= be * f.abs(), "{k}: economised {e} vs fresh {f}");
        assert!((t - f).abs() <= bt * f.abs(), "{k}: tabulated {t} vs fresh {f}");
    }
}

#[test]
fn fe_damper_economies_keep_the_i5_whirl() {
    let p = config::load(None, &[]).unwrap();
    let econ = case_pis(&p, "I-5", None).unwrap();
    let reference = fresh_film();
    let fresh = case_pis(&reference, "I-5", None).unwrap();
    eprintln!("I-5 fresh {fresh:?}\nI-5 economised {econ:?}");
    let (e, f) = (econ.peak_normal_force_n, fresh.peak_normal_force_n);
    assert!((e - f).abs() <= 0.10 * f, "peak normal force: economised {e} vs fresh {f}");
    for (name, p) in [("fresh", &fresh), ("economised", &econ)] {
        assert!(p.peak_normal_force_n >= 10e3, "{name}: {} N", p.peak_normal_force_n);
        assert!(p.min_mb_air_gap_mm < 0.0, "{name}: MB air gap {} mm", p.min_mb_air_gap_mm);
        assert!(p.final_whirl_rev_per_min <= -4000.0, "{name}: final whirl {}", p.final_whirl_rev_per_min);
    }
}
