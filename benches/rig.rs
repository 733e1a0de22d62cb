//! Rig benchmark: task execution time per tick at 10 kHz in free mode, levitated and through a
//! whole drop (a power-loss failure of all bearings) with the full detailed models, as a fraction
//! of the tick period, with the bundled adaptive steps and with fixed 12.5 µs steps; with the
//! machine's floor measured in the same run. `cargo bench --bench rig` (config overrides after
//! `--`, e.g. `-- sfd.model=\"short_bearing\"`).

mod common;

use flywheel_hil::config;
use flywheel_hil::rig::clock::RealClock;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::faults::parse_fault;
use flywheel_hil::rig::{run_loop, LoopMode, LoopStats, Rig};

fn report(label: &str, s: &LoopStats, period_us: f64) {
    let (p50, p99, max) = (s.tet_percentile_us(0.5), s.tet_percentile_us(0.99), s.tet_percentile_us(1.0));
    println!(
        "{label}: {} ticks; TET p50 {p50:.1} µs ({:.0}% of the {period_us:.0} µs period), p99 {p99:.1} µs ({:.0}%), max {max:.1} µs ({:.0}%)",
        s.ticks,
        100.0 * p50 / period_us,
        100.0 * p99 / period_us,
        100.0 * max / period_us
    );
}

fn main() {
    println!("machine floor: {:.2} ns per dependent fma+sqrt step", common::machine_floor_ns_per_op());
    // Overrides after `--`, e.g. `cargo bench --bench rig -- sfd.model="short_bearing"`.
    let set: Vec<String> = std::env::args().skip(1).filter(|a| a.contains('=')).collect();
    // The bundled (adaptive) steps, then fixed Kutta–Merson steps of 12.5 µs (8 a 10 kHz tick).
    let mut fixed = set.clone();
    fixed.push("integrator.fixed_step_s=1.25e-5".into());
    for (label, set) in [("adaptive steps", &set), ("fixed 12.5 µs steps", &fixed)] {
        let (p, cfg) = config::load_rig(None, set).unwrap();
        let p = config::with_case(&p, "I-3", set).unwrap();
        let period_us = 1e6 / cfg.tick_rate_hz;
        let mut rig = Rig::new(p, cfg.clone()).unwrap();
        let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        let clock = RealClock::new();
        let lev = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, 3000, |_| {}).unwrap();
        report(&format!("{label}, levitated at 40,000 rev/min"), &lev, period_us);
        let (f, _) = parse_fault("mb:all:power_loss").unwrap();
        rig.inject(f, None);
        let drop = run_loop(&mut rig, &mut ctl, &clock, LoopMode::Free, 5000, |_| {}).unwrap();
        report(&format!("{label}, drop (all bearings lose power; 0.5 s)"), &drop, period_us);
    }
}
