//! Finite-element damper benchmark at the paper's 32 × 10 mesh: one force evaluation with
//! cavitation between re-factorisations, one re-factorisation, and the drop's real-time factor
//! with the FE damper against the short-bearing one. `cargo bench --bench sfd`.

use std::hint::black_box;
use std::time::Instant;

use flywheel_hil::config;
use flywheel_hil::model::sfd_fe::{FeSfd, Mesh};
use flywheel_hil::sim::drop::DropSim;

fn main() {
    let base = config::load(None, &[]).expect("bundled config");
    let sf = &base.sfd;
    let geom = sf.geometry();
    let c = geom.clearance_m;
    let mu = sf.viscosity_pa_s;
    // A journal at ε = 0.4 whirling at 667 Hz: about a third of the film cavitates.
    let (x, y, vx, vy) = (0.4 * c, 0.0, 0.0, 0.4 * c * 4189.0);
    let mut fe = FeSfd::new(geom, Mesh { n_circ: 32, n_axial: 10 }, 1.0).unwrap();
    let f = fe.force(x, y, vx, vy, mu);
    let n = 20_000;
    let start = Instant::now();
    for k in 0..n {
        // Tiny velocity changes: same matrix, same cavitated set, a new right-hand side.
        let d = 1.0 + 1e-6 * (k % 7) as f64;
        black_box(fe.force(black_box(x), y, vx * d, vy * d, mu));
    }
    let eval_us = start.elapsed().as_secs_f64() * 1e6 / n as f64;
    let m = 2_000;
    let start = Instant::now();
    for k in 0..m {
        let xx = if k % 2 == 0 { 0.4 * c } else { 0.41 * c };
        black_box(fe.update_matrix(black_box(xx), y));
    }
    let refactor_us = start.elapsed().as_secs_f64() * 1e6 / m as f64;
    println!(
        "FE film 32x10 at ε = 0.4 ({:.0}% cavitated): force evaluation between re-factorisations {eval_us:.1} µs; one re-factorisation {refactor_us:.1} µs",
        100.0 * f.cavitated_fraction
    );
    // A set change the low-rank layer takes: two squeeze directions 0.1 rad apart, whose
    // cavitated sets differ by a few boundary nodes, called in turn at one matrix (after the
    // first two calls every column is held).
    let mut fe = FeSfd::new(geom, Mesh { n_circ: 32, n_axial: 10 }, 1.0).unwrap();
    let v = 0.4 * c * 4189.0;
    let dirs = [(0.0f64, v), (-v * 0.1f64.sin(), v * 0.1f64.cos())];
    for &(vx, vy) in dirs.iter().cycle().take(4) {
        fe.force(x, y, vx, vy, mu);
    }
    let before = fe.counters();
    let start = Instant::now();
    for k in 0..n {
        let (vx, vy) = dirs[k % 2];
        black_box(fe.force(black_box(x), y, vx, vy, mu));
    }
    let change_us = start.elapsed().as_secs_f64() * 1e6 / n as f64;
    let after = fe.counters();
    println!(
        "  a set change through the low-rank layer: {change_us:.1} µs a call ({:.2} set changes, {} factorisations, {} solves over {n} calls)",
        (after.cavitation_iterations - before.cavitation_iterations) as f64 / n as f64,
        after.factorisations - before.factorisations,
        after.solves - before.solves
    );
    for (label, sets) in [
        ("finite_element (default)", vec![]),
        ("short_bearing", vec!["sfd.model=\"short_bearing\"".to_string()]),
    ] {
        let p = config::load(None, &sets).unwrap();
        let p = config::with_case(&p, "I-3", &sets).unwrap();
        // Best and median of five runs, as `benches/drop.rs`: this machine's speed drifts by a
        // few per cent between runs, and a single run cannot tell 1.97 from 2.03.
        let mut walls = Vec::new();
        let mut last = None;
        for _ in 0..5 {
            let mut sim = DropSim::new(p.drop_params()).unwrap();
            let start = Instant::now();
            let r = sim.run(p.scenario.output_interval_s, |s| {
                black_box(s);
            });
            walls.push(start.elapsed().as_secs_f64());
            last = Some((sim, r.unwrap()));
        }
        let (sim, r) = last.unwrap();
        walls.sort_by(f64::total_cmp);
        let (best, median) = (walls[0], walls[walls.len() / 2]);
        let (solves, updates, rows) = match &sim.model.film {
            flywheel_hil::model::damper::FilmModel::FiniteElement(f) => {
                let c = [f.fe[0].counters(), f.fe[1].counters()];
                (
                    f.solves,
                    c[0].matrix_updates + c[1].matrix_updates,
                    c[0].factorised_rows + c[1].factorised_rows,
                )
            }
            _ => (0, 0, 0),
        };
        println!(
            "case I-3 with {label} (with its time series): {:.3} s simulated, wall best {best:.3} s, median {median:.3} s; real-time factor best {:.2}, median {:.2}; {solves} FE solves, {updates} matrix re-assemblies, {rows} rows factorised",
            r.simulated_time_s,
            r.simulated_time_s / best,
            r.simulated_time_s / median,
        );
    }
}
