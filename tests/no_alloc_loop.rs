//! Once armed, the rig's loop — the timing contract's answer buffer, pacing, the overload
//! policy's counters, the statistics, the rig's tick with its sensors and the in-process
//! controller — touches the heap not once per tick.

mod common;

use flywheel_hil::config;
use flywheel_hil::rig::clock::MockClock;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::{run_loop, LoopMode, Rig};

#[global_allocator]
static GLOBAL: common::Counting = common::Counting;

#[test]
fn a_levitated_tick_of_the_loop_does_not_allocate() {
    for mode in [LoopMode::Realtime, LoopMode::Paced, LoopMode::Lockstep, LoopMode::Free] {
        let (p, cfg) = config::load_rig(None, &[]).unwrap();
        let p = config::with_case(&p, "I-3", &[]).unwrap();
        let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
        let mut rig = Rig::new(p, cfg).unwrap();
        let clock = MockClock::new();
        // Allocations counted between tick 200 (warm) and tick 1200, from inside the loop.
        let mut at = [0usize; 2];
        run_loop(&mut rig, &mut ctl, &clock, mode, 1200, |r| {
            clock.advance_ns(20_000);
            match r.ticks() {
                200 => at[0] = common::allocations(),
                1200 => at[1] = common::allocations(),
                _ => {}
            }
        })
        .unwrap();
        assert!(rig.first_contact_s().is_none());
        assert_eq!(at[1] - at[0], 0, "{mode:?}: allocations in 1000 ticks");
    }
}

/// The excitations' sines are summed from fixed slots: a tick with a full multi-sine on one axis
/// and a sine on another touches the heap no more than a plain one.
#[test]
fn a_tick_with_excitations_active_does_not_allocate() {
    use flywheel_hil::rig::faults::parse_fault;
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let mut rig = Rig::new(p, cfg).unwrap();
    // Active from tick 100, before the count starts (their activation is said as an event).
    for spec in ["top_x:90", "top_x:250", "top_x:700", "top_x:1800", "axial:40"] {
        let (f, at) = parse_fault(&format!("excite:{spec}:2e-6@0.01")).unwrap();
        rig.inject(f, at, &mut Vec::new()).unwrap();
    }
    let clock = MockClock::new();
    let mut at = [0usize; 2];
    run_loop(&mut rig, &mut ctl, &clock, LoopMode::Lockstep, 1200, |r| {
        clock.advance_ns(20_000);
        match r.ticks() {
            200 => at[0] = common::allocations(),
            1200 => at[1] = common::allocations(),
            _ => {}
        }
    })
    .unwrap();
    assert_eq!(rig.active_fault_ids().count(), 5);
    assert!(rig.first_contact_s().is_none());
    assert_eq!(at[1] - at[0], 0, "allocations in 1000 ticks");
}
