//! Rig benchmark: task execution time per tick at 10 kHz in free mode, levitated and through a
//! whole drop (a power-loss failure of all bearings) with the full detailed models, as a fraction
//! of the tick period, with the bundled adaptive steps and with fixed steps (rig.steps_per_tick); with the
//! machine's floor measured in the same run, and its own tail (a fixed workload timed like a
//! tick). The rig's film is the bundled one (the FE film's table; `-- rig.film_table=false` for
//! the direct solver). `cargo bench --bench rig` (config overrides after
//! `--`, e.g. `-- sfd.model=\"short_bearing\"`). The drop's ticks are then split by their TET
//! (fastest 50%, 50–90%, 90–99%, slowest 1%) with what each band did on average: steps,
//! evaluations, events, and the FE film's refreshes, factorisations, cavitated-set changes, matrix
//! updates, factors prepared ahead and solves, so that the tail's cause is in every run's output;
//! then how the matrix updates were met (prepared ahead, waited for the preparing thread, built in
//! the tick).

mod common;

use flywheel_hil::config;
use flywheel_hil::model::damper::FilmModel;
use flywheel_hil::rig::clock::RealClock;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::faults::parse_fault;
use flywheel_hil::rig::runner::RunReport;
use flywheel_hil::rig::{run_loop, LoopMode, Rig};

fn report(label: &str, s: &RunReport, period_us: f64) {
    let (p50, p99, max) = (s.tet_percentile_us(0.5), s.tet_percentile_us(0.99), s.tet_percentile_us(1.0));
    println!(
        "{label}: {} ticks; TET p50 {p50:.1} µs ({:.0}% of the {period_us:.0} µs period), p99 {p99:.1} µs ({:.0}%), max {max:.1} µs ({:.0}%)",
        s.status.ticks,
        100.0 * p50 / period_us,
        100.0 * p99 / period_us,
        100.0 * max / period_us
    );
}

/// Cumulative work counters of the rig: integrator steps (accepted + rejected), evaluations,
/// events, and over both FE films: refreshes, factorisations, set changes, matrix updates.
fn work(rig: &Rig) -> [u64; 9] {
    let s = rig.integrator.stats;
    let mut w = [s.accepted_steps + s.rejected_steps, s.rhs_evaluations, s.events, 0, 0, 0, 0, 0, 0];
    if let FilmModel::FiniteElement(fe) = &rig.model.film {
        w[3] = fe.solves;
        for j in 0..2 {
            let k = fe.fe[j].counters();
            w[4] += k.factorisations;
            w[5] += k.cavitation_iterations;
            w[6] += k.matrix_updates;
            w[7] += k.prepared_adoptions;
            w[8] += k.solves;
        }
    }
    w
}

/// The drop's ticks in TET bands, with each band's mean TET and mean work per tick.
fn tail_breakdown(s: &RunReport, per_tick: &[[u64; 9]]) {
    let mut order: Vec<usize> = (0..per_tick.len().min(s.tet_ns.len())).collect();
    order.sort_by_key(|&i| s.tet_ns[i]);
    let n = order.len();
    println!(
        "  ticks by TET     mean TET   steps   evals  events  refreshes  factorisations  set changes  matrix updates  prepared  solves"
    );
    for (name, band) in [
        ("fastest 50%", 0..n / 2),
        ("50-90%", n / 2..n * 9 / 10),
        ("90-99%", n * 9 / 10..n * 99 / 100),
        ("slowest 1%", n * 99 / 100..n),
    ] {
        let m = band.len().max(1) as f64;
        let mut sum = [0.0; 9];
        let mut tet = 0.0;
        for &i in &order[band] {
            for (a, w) in sum.iter_mut().zip(per_tick[i]) {
                *a += w as f64;
            }
            tet += s.tet_ns[i] as f64 / 1e3;
        }
        let [st, ev, evt, rf, fa, sc, mu, pa, so] = sum.map(|v| v / m);
        println!(
            "  {name:<14} {:8.1} µs {st:7.1} {ev:7.1} {evt:7.2} {rf:10.2} {fa:15.2} {sc:12.2} {mu:15.2} {pa:9.2} {so:7.2}",
            tet / m
        );
    }
    let with_factorisation = order.iter().filter(|&&i| per_tick[i][4] > 0).count();
    println!(
        "  ticks with at least one factorisation: {with_factorisation} of {n} ({:.1}%)",
        100.0 * with_factorisation as f64 / n.max(1) as f64
    );
    let with_update = order.iter().filter(|&&i| per_tick[i][6] > 0).count();
    println!(
        "  ticks with at least one matrix update: {with_update} of {n} ({:.1}%)",
        100.0 * with_update as f64 / n.max(1) as f64
    );
}

fn main() {
    let floor = common::machine_floor_ns_per_op();
    println!("machine floor: {floor:.2} ns per dependent fma+sqrt step");
    let (t50, t99, tmax) = common::machine_tail_us(floor, 30.0, 5000);
    println!(
        "machine tail: a fixed ≈30 µs workload timed 5000 times like a tick: p50 {t50:.1} µs, p99 {t99:.1} µs, max {tmax:.1} µs"
    );
    // Overrides after `--`, e.g. `cargo bench --bench rig -- sfd.model="short_bearing"`.
    let set: Vec<String> = std::env::args().skip(1).filter(|a| a.contains('=')).collect();
    // The bundled (adaptive) steps, then the real-time configuration: `--steps-per-tick N` fixed
    // steps a tick (8 by default: 12.5 µs at 10 kHz).
    let n: u32 = common::arg("--steps-per-tick", 8);
    let mut fixed = set.clone();
    fixed.push(format!("rig.steps_per_tick={n}"));
    let fixed_label = format!("{n} fixed steps a tick");
    for (label, set) in [("adaptive steps", &set), (fixed_label.as_str(), &fixed)] {
        let (p, cfg) = config::load_rig(None, set).unwrap();
        let p = config::with_case(&p, "I-3", set).unwrap();
        let period_us = 1e6 / cfg.tick_rate_hz;
        let mut rig = Rig::new(p, cfg.clone()).unwrap();
        let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        let clock = RealClock::new();
        let lev = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, 3000, |_| {}).unwrap().report;
        report(&format!("{label}, levitated at 40,000 rev/min"), &lev, period_us);
        let (f, _) = parse_fault("mb:all:power_loss").unwrap();
        rig.inject(f, None, &mut Vec::new()).unwrap();
        let mut last = work(&rig);
        let mut per_tick = Vec::with_capacity(5000);
        let drop = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, 5000, |r| {
            let now = work(r);
            per_tick.push(std::array::from_fn(|k| now[k] - last[k]));
            last = now;
        })
        .unwrap()
        .report;
        report(&format!("{label}, drop (all bearings lose power; 0.5 s)"), &drop, period_us);
        tail_breakdown(&drop, &per_tick);
        if let FilmModel::FiniteElement(fe) = &rig.model.film {
            let k = [fe.fe[0].counters(), fe.fe[1].counters()];
            let sum = |f: fn(&flywheel_hil::model::sfd_fe::SfdCounters) -> u64| f(&k[0]) + f(&k[1]);
            println!(
                "  matrix updates {}, of which prepared ahead {} (waited for the thread {}, built in the tick {})",
                sum(|c| c.matrix_updates),
                sum(|c| c.prepared_adoptions),
                sum(|c| c.prepared_waits),
                sum(|c| c.prepared_built_here)
            );
        }
    }
}
