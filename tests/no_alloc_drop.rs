//! Once built, the drop simulator's stepping — integrator, contacts, FE films, bearing table,
//! thermal networks, PI tracking — touches the heap not once: what the real-time rig needs
//! when it steps the physics every tick.

mod common;

use flywheel_hil::config;
use flywheel_hil::sim::drop::DropSim;

#[global_allocator]
static GLOBAL: common::Counting = common::Counting;

#[test]
fn stepping_a_drop_does_not_allocate() {
    // Every one-step method: the two explicit ones and the linearly implicit Rosenbrock-W (its
    // block Jacobian and LU live in storage made once, at construction).
    for method in ["kutta_merson4", "dormand_prince5", "rosenbrock_w"] {
        steps_without_allocating(method, &[]);
    }
    // The rig's: the IMEX pair (its linear blocks and stage values live in the integrator) on
    // the tabulated film (built once, at construction).
    steps_without_allocating("imex_ark4", &["sfd.model=\"finite_element_table\"".into()]);
}

fn steps_without_allocating(method: &str, extra: &[String]) {
    let mut sets = vec![format!("integrator.method={method}")];
    sets.extend_from_slice(extra);
    let p = config::load(None, &sets).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    // Through release, first contacts and rolling: 60 ticks of 100 µs, as the rig would call.
    sim.advance_to(0.001).unwrap();
    let before = common::allocations();
    for k in 2..=60 {
        sim.advance_to(k as f64 * 1e-4 + 0.001).unwrap();
    }
    let _ = sim.sample();
    let after = common::allocations();
    assert!(sim.integrator.stats.events > 0, "the window must include contact events");
    assert_eq!(after - before, 0, "{method}: allocations while stepping");
}
