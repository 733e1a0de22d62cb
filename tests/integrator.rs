//! The three one-step methods on the assembled system. At the bundled tolerances each must
//! reproduce case I-3's performance indices of a tight reference: Dormand–Prince at rtol 1e-8
//! with every absolute tolerance 1/100 of the bundled one. Measured with the bundled rig: the
//! largest differences are on the peak normal force, a maximum over impacts: −1.21% (the IMEX
//! method), −0.91% (Kutta–Merson), −0.47% (Dormand–Prince; +0.59% on the max drag power); two
//! reference runs a decade of tolerance apart differ by up to 6% on the final whirl rate of the
//! chaotic cases (III-5). So 1.5% is the honest bound here. ≈ 5 s in release.

use flywheel_hil::app::drop::case_pis;
use flywheel_hil::config;

fn pis(sets: &[&str]) -> serde_json::Value {
    let p = config::load(None, &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
    serde_json::to_value(case_pis(&p, "I-3", None).unwrap()).unwrap()
}

const REFERENCE: [&str; 8] = [
    "integrator.method=dormand_prince5",
    "integrator.rtol=1e-8",
    "integrator.atol_position_m=1e-12",
    "integrator.atol_velocity_m_s=1e-7",
    "integrator.atol_angle_rad=1e-11",
    "integrator.atol_rate_rad_s=1e-6",
    "integrator.atol_energy_j=1e-5",
    "integrator.atol_temperature_c=1e-7",
];

/// Asserts every one of the 14 PIs of `got` within `bound` (relative) of `reference`.
fn assert_pis_within(label: &str, reference: &serde_json::Value, got: &serde_json::Value, bound: f64) {
    let mut compared = 0;
    for (k, r) in reference.as_object().unwrap() {
        let (r, g) = (r.as_f64().unwrap(), got[k].as_f64().unwrap());
        eprintln!("{label:16} {k:28} reference {r:12.5} got {g:12.5} ({:+.3}%)", 100.0 * (g - r) / r.abs());
        assert!((g - r).abs() <= bound * r.abs(), "{label} {k}: {g} vs reference {r}");
        compared += 1;
    }
    assert_eq!(compared, 14, "all 14 PIs compared");
}

/// The real-time rig's option: fixed Kutta–Merson steps, 8 per 100 µs tick. Stable on the races'
/// fastest mode but no longer following its ringing to the tolerance, so the bound is wider:
/// measured −1.77% (peak normal force; every other PI within 0.36%).
#[test]
fn fixed_kutta_merson_steps_of_12_5_us_keep_i3_pis_within_two_percent() {
    let got = pis(&["integrator.fixed_step_s=1.25e-5"]);
    assert_pis_within("fixed 12.5 µs", &pis(&REFERENCE), &got, 0.02);
}

/// The rig's real-time option with its method: fixed IMEX steps, 7 per 100 µs tick, the held
/// film's damping implicit (stable on every mode, docs/integrator.md §2.4).
#[test]
fn fixed_imex_steps_of_14_3_us_keep_i3_pis_within_two_percent() {
    let got = pis(&["integrator.method=imex_ark4", "integrator.fixed_step_s=1.4285714285714285e-5"]);
    assert_pis_within("fixed IMEX 14.3 µs", &pis(&REFERENCE), &got, 0.02);
}

#[test]
fn every_method_reproduces_i3_pis_of_a_tight_reference_within_one_and_a_half_percent() {
    let reference = pis(&REFERENCE);
    for method in ["kutta_merson4", "dormand_prince5", "rosenbrock_w", "imex_ark4"] {
        let got = pis(&[&format!("integrator.method={method}")]);
        assert_pis_within(method, &reference, &got, 0.015);
    }
}

#[test]
fn the_method_in_use_is_the_configured_one() {
    use flywheel_hil::sim::drop::DropSim;
    use flywheel_hil::sim::ode::Method;
    let p = config::load(None, &[]).unwrap();
    assert_eq!(p.integrator.method, Method::KuttaMerson4, "the bundled default");
    for (name, m) in [
        ("kutta_merson4", Method::KuttaMerson4),
        ("dormand_prince5", Method::DormandPrince5),
        ("rosenbrock_w", Method::RosenbrockW),
        ("imex_ark4", Method::ImexArk4),
    ] {
        let p = config::load(None, &[format!("integrator.method={name}")]).unwrap();
        let mut sim = DropSim::new(config::with_case(&p, "I-3", &[]).unwrap().drop_params()).unwrap();
        assert_eq!(sim.integrator.method(), m);
        sim.advance_to(0.01).unwrap();
        // Only the implicit method evaluates block Jacobians; the drop has touched down by 10 ms.
        assert_eq!(sim.integrator.stats.jacobians > 0, m == Method::RosenbrockW, "{name}");
        assert!(sim.integrator.stats.events > 0);
        // Evaluations per attempted step: 5 (Kutta–Merson; 4 for a rejected step) or 6
        // (Dormand–Prince; the IMEX pair, 5 for a rejected step), plus the events' and the film
        // refreshes' few.
        let st = sim.integrator.stats;
        let per_step = st.rhs_evaluations as f64 / (st.accepted_steps + st.rejected_steps) as f64;
        match m {
            Method::KuttaMerson4 => assert!((4.9..5.7).contains(&per_step), "{name}: {per_step}"),
            Method::DormandPrince5 => assert!((6.0..6.7).contains(&per_step), "{name}: {per_step}"),
            Method::ImexArk4 => assert!((5.8..6.7).contains(&per_step), "{name}: {per_step}"),
            Method::RosenbrockW => {}
        }
    }
}

/// The drop's state-only event values (contact gaps, slip velocities, the film's and the
/// housing's eccentricity thresholds) equal what `event_values` reads after a full evaluation at
/// the same point, at every step of the first 0.15 s of I-3 (flight, impacts, slip and roll), and
/// cover the events that fire most.
#[test]
fn state_only_event_values_equal_the_evaluated_ones() {
    use flywheel_hil::model::flywheel::{ev, N, NE};
    use flywheel_hil::sim::drop::DropSim;
    use flywheel_hil::sim::ode::HybridSystem;
    let p = config::load(None, &[]).unwrap();
    let mut sim = DropSim::new(config::with_case(&p, "I-3", &[]).unwrap().drop_params()).unwrap();
    let mut compared = [0u32; NE];
    let mut dy = [0.0; N];
    let mut g = [0.0; NE];
    sim.integrator
        .advance_to(&mut sim.model, 0.15, |v, m| {
            m.rhs(v.t_end, v.y_end, &v.modes_during, &mut dy);
            m.event_values(&v.modes_during, &mut g);
            for i in 0..NE {
                if let Some(s) = m.state_event_value(v.t_end, v.y_end, &v.modes_during, i) {
                    assert_eq!(s.to_bits(), g[i].to_bits(), "event {i} at t = {}: {s} vs {}", v.t_end, g[i]);
                    compared[i] += 1;
                }
            }
        })
        .unwrap();
    let st = sim.integrator.stats;
    for i in
        [ev::RADIAL_CONTACT[0], ev::RADIAL_CONTACT[1], ev::AXIAL_CONTACT, ev::FILM_CUTOFF[1], ev::HOUSING[1]]
    {
        assert!(compared[i] as u64 >= st.accepted_steps, "event {i} compared {} times", compared[i]);
    }
    // Slip velocities are state-only while slipping; a stuck contact's margin needs the forces.
    assert!(compared[ev::RADIAL_FRICTION[1]] > 1000, "{compared:?}");
    assert!(st.events > 100 && st.location_evaluations < st.events, "{st:?}");
}
