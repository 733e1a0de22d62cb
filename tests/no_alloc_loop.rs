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
