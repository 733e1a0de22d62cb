//! The two one-step methods on the assembled system: the linearly implicit Rosenbrock-W method
//! (catcher-bearing races and rotor implicit) must reproduce case I-3's performance indices of the
//! explicit Dormand–Prince method. Both run at the bundled tolerances; the explicit run at
//! rtol 1e-8 differs from the one at 1e-6 by up to 0.5% (peak normal force), so 1% is the
//! honest bound for two methods that each converge. ≈ 2 s in release.

use flywheel_hil::{app, config};

#[test]
fn rosenbrock_w_reproduces_i3_pis_of_dormand_prince_within_one_percent() {
    let explicit = config::load(None, &["integrator.method=dormand_prince5".into()]).unwrap();
    let implicit = config::load(None, &["integrator.method=rosenbrock_w".into()]).unwrap();
    let dp = serde_json::to_value(app::case_pis(&explicit, "I-3", None).unwrap()).unwrap();
    let rw = serde_json::to_value(app::case_pis(&implicit, "I-3", None).unwrap()).unwrap();
    let mut compared = 0;
    for (k, d) in dp.as_object().unwrap() {
        let (d, r) = (d.as_f64().unwrap(), rw[k].as_f64().unwrap());
        eprintln!(
            "{k:28} Dormand–Prince {d:12.5} Rosenbrock-W {r:12.5} ({:+.3}%)",
            100.0 * (r - d) / d.abs()
        );
        assert!((r - d).abs() <= 0.01 * d.abs(), "{k}: Rosenbrock-W {r} vs Dormand–Prince {d}");
        compared += 1;
    }
    assert_eq!(compared, 14, "all 14 PIs compared");
}

#[test]
fn the_method_in_use_is_the_configured_one() {
    use flywheel_hil::sim::drop::DropSim;
    use flywheel_hil::sim::ode::Method;
    for (name, m) in [("dormand_prince5", Method::DormandPrince5), ("rosenbrock_w", Method::RosenbrockW)] {
        let p = config::load(None, &[format!("integrator.method={name}")]).unwrap();
        let mut sim = DropSim::new(config::with_case(&p, "I-3", &[]).unwrap()).unwrap();
        assert_eq!(sim.integrator.method(), m);
        sim.advance_to(0.01).unwrap();
        // Only the implicit method evaluates block Jacobians; the drop has touched down by 10 ms.
        assert_eq!(sim.integrator.stats.jacobians > 0, m == Method::RosenbrockW, "{name}");
        assert!(sim.integrator.stats.events > 0);
    }
}
