//! Drop-simulator benchmark: real-time factor of cases I-3 and I-5 on one core, the cost of one
//! right-hand-side evaluation, and the machine's own floor measured in the same run.
//!
//! `cargo bench --bench drop` (add `-- --quick` for one repetition). Reports, never asserts:
//! timing belongs here, not in tests.

mod common;

use std::hint::black_box;
use std::time::Instant;

use flywheel_hil::config;
use flywheel_hil::model::flywheel::{FlywheelModel, N};
use flywheel_hil::sim::drop::DropSim;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let reps = if quick { 1 } else { 3 };
    let base = config::load(None, &[]).expect("bundled config");
    println!("machine floor: {:.2} ns per dependent fma+sqrt step", common::machine_floor_ns_per_op());

    // One rhs evaluation at a state in the middle of a drop (radial and axial contact active).
    let p = config::with_case(&base, "I-3", &[]).unwrap();
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    sim.advance_to(0.2).unwrap();
    let (t, y, modes) = (sim.integrator.t, sim.integrator.y, sim.integrator.modes);
    let mut model = FlywheelModel::new(p.model_params()).unwrap();
    let mut dy = [0.0; N];
    let n_eval = 2_000_000;
    let start = Instant::now();
    for _ in 0..n_eval {
        model.eval(black_box(t), black_box(&y), black_box(&modes), &mut dy);
        black_box(&dy);
    }
    let eval_ns = start.elapsed().as_secs_f64() * 1e9 / n_eval as f64;
    println!("rhs evaluation (mid-drop, modes {:?}): {eval_ns:.0} ns", modes);

    // The two cases with the default (Kutta–Merson), and I-3 with the other methods and with
    // the fixed-step option (docs/integrator.md).
    let with = |s: &str| config::load(None, &[s.to_string()]).expect("bundled config");
    let dopri = with("integrator.method=dormand_prince5");
    let implicit = with("integrator.method=rosenbrock_w");
    let fixed = with("integrator.fixed_step_s=1.25e-5");
    let bare_ring = with("catcher.race_spin_inertia=\"bare_ring\"");
    // Each with the paper's 40 µs output samples (`drop`'s time series); I-3 also as the
    // parametric study runs it, PIs only (`DropSim::run_pis`).
    for (case, label, base, samples) in [
        ("I-3", "I-3", &base, true),
        ("I-3", "I-3 (PIs only, no time series)", &base, false),
        ("I-3", "I-3 (bare-ring race inertia)", &bare_ring, true),
        ("I-5", "I-5", &base, true),
        ("I-3", "I-3 (Dormand–Prince)", &dopri, true),
        ("I-3", "I-3 (Rosenbrock-W)", &implicit, true),
        ("I-3", "I-3 (fixed 12.5 µs Kutta–Merson steps)", &fixed, true),
    ] {
        let p = config::with_case(base, case, &[]).unwrap();
        let mut walls = Vec::new();
        let mut last = None;
        for _ in 0..reps {
            let mut sim = DropSim::new(p.drop_params()).unwrap();
            let start = Instant::now();
            let r = if samples {
                sim.run(p.scenario.output_interval_s, |s| {
                    black_box(s);
                })
            } else {
                sim.run_pis()
            };
            walls.push(start.elapsed().as_secs_f64());
            last = Some(r.expect("drop runs"));
        }
        let r = last.unwrap();
        let best = walls.iter().cloned().fold(f64::INFINITY, f64::min);
        let med = median(&mut walls);
        let s = r.stats;
        println!(
            "case {label}: {:.3} s simulated; wall best {best:.3} s, median {med:.3} s; real-time factor best {:.2}, median {:.2}; \
             {} steps ({} rejected), {} rhs evaluations ({:.0} ns each incl. integrator), {} events, {} Jacobians",
            r.simulated_time_s,
            r.simulated_time_s / best,
            r.simulated_time_s / med,
            s.accepted_steps,
            s.rejected_steps,
            s.rhs_evaluations,
            best * 1e9 / s.rhs_evaluations as f64,
            s.events,
            s.jacobians
        );
    }
}
