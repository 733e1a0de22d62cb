//! The rig's one loop on a mock clock, behind a scripted port: arming, the timing contract at
//! each delay (early, late, duplicate answers), the overload policy, the wall-time watchdog and
//! paced mode. The port delivers the reference controller's answers at scripted arrival times;
//! nothing here reads the wall clock.

use std::cell::RefCell;

use flywheel_hil::config;
use flywheel_hil::rig::clock::{Clock, MockClock};
use flywheel_hil::rig::controller::{Controller, Observation, ReferenceController};
use flywheel_hil::rig::runner::{
    self, Answer, LoopControl, LoopError, LoopStatus, Port, RunOptions, RunReport,
};
use flywheel_hil::rig::{run_loop, EventSink, LoopMode, Rig, RigEvent};

const T: u64 = 100_000; // the 10 kHz period [ns]

fn rig(set: &[&str]) -> (Rig, ReferenceController) {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let (p, cfg) = config::load_rig(None, &set).unwrap();
    let p = config::with_case(&p, "I-3", &set).unwrap();
    let ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    (Rig::new(p, cfg).unwrap(), ctl)
}

/// When the answer to sample k, sent at clock time `now`, arrives after it was sent [ns]; `None`:
/// never.
type Delay = Box<dyn Fn(u64, u64) -> Option<u64>>;

/// The reference controller behind a scripted network: each sample's answer arrives `delay(k)`
/// after the sample was sent, `copies` times; each tick costs `cost(k)` of clock time after its
/// sample is out.
struct Scripted<'a> {
    clock: &'a MockClock,
    ctl: ReferenceController,
    delay: Delay,
    cost: Box<dyn Fn(u64) -> u64>,
    copies: usize,
    pending: Vec<Answer>,
    answered: Option<u64>,
    sends: RefCell<Vec<(u64, bool)>>,
    events: Vec<RigEvent>,
}

impl<'a> Scripted<'a> {
    fn new(clock: &'a MockClock, ctl: ReferenceController, delay: Delay) -> Self {
        Self {
            clock,
            ctl,
            delay,
            cost: Box::new(|_| 0),
            copies: 1,
            pending: Vec::new(),
            answered: None,
            sends: RefCell::new(Vec::new()),
            events: Vec::new(),
        }
    }
}

impl EventSink for Scripted<'_> {
    fn emit(&mut self, event: RigEvent) {
        self.events.push(event);
    }
}

impl Port for Scripted<'_> {
    fn expected(&self) -> String {
        "the scripted controller".into()
    }
    fn send_sample(&mut self, obs: &Observation, epoch: u64, repeat: bool) {
        self.sends.borrow_mut().push((obs.tick, repeat));
        // A controller answers each sample once (a repeat of an answered one is not stepped).
        if self.answered.is_some_and(|t| t >= obs.tick) {
            return;
        }
        let Some(d) = (self.delay)(obs.tick, self.clock.now_ns()) else { return };
        let command = self.ctl.step(obs);
        self.answered = Some(obs.tick);
        for _ in 0..self.copies {
            self.pending.push(Answer { tick: obs.tick, epoch, command, arrived_ns: self.clock.now_ns() + d });
        }
    }
    fn next_answer(&mut self, until_ns: u64) -> Option<Answer> {
        let i = (0..self.pending.len()).min_by_key(|&i| self.pending[i].arrived_ns);
        match i.filter(|&i| self.pending[i].arrived_ns <= until_ns) {
            Some(i) => {
                let a = self.pending.remove(i);
                self.clock.sleep_until_ns(a.arrived_ns);
                Some(a)
            }
            None => {
                self.clock.sleep_until_ns(until_ns);
                None
            }
        }
    }
    fn after_tick(&mut self, rig: &mut Rig, _ctl: &mut LoopControl, _s: &LoopStatus) {
        self.clock.advance_ns((self.cost)(rig.ticks()));
    }
}

fn run(rig: &mut Rig, port: &mut Scripted, mode: LoopMode, ticks: u64) -> Result<RunReport, LoopError> {
    let mut o = RunOptions::new(mode, rig.cfg.tick_rate_hz);
    o.ticks = Some(ticks);
    let clock = port.clock;
    runner::run(rig, port, clock, o)
}

/// The in-process lockstep run at the rig's delay: the reference trajectory.
fn lockstep_digest(set: &[&str], ticks: u64) -> u64 {
    let (mut r, mut c) = rig(set);
    run_loop(&mut r, &mut c, &MockClock::new(), LoopMode::Lockstep, ticks, |_| {}).unwrap();
    r.state_digest()
}

#[test]
fn realtime_with_every_answer_on_time_is_lockstep_bit_for_bit_at_each_delay() {
    for d in 1..=3u64 {
        let set = [format!("rig.command_delay_ticks={d}")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let clock = MockClock::new();
        let (mut r, c) = rig(&set);
        // Answers come at scattered times within their budget: d periods after the sample, less
        // the 20 µs each tick costs after its sample is out; a few come within the wait.
        let budget = d * T - 20_000;
        let mut p = Scripted::new(
            &clock,
            c,
            Box::new(move |k, _| Some(if k % 7 == 3 { budget + 30_000 } else { (k * 7919) % budget })),
        );
        p.cost = Box::new(|_| 20_000);
        let rep = run(&mut r, &mut p, LoopMode::Realtime, 600).unwrap();
        let s = &rep.status;
        assert_eq!(s.ticks, 600);
        assert_eq!(s.commands_due, 600 - (d - 1), "d = {d}: ticks 1..d-1 have nothing due");
        assert_eq!(s.late_commands, 0, "d = {d}");
        assert!(s.commands_waited > 50, "d = {d}: some answers came within the wait: {s:?}");
        assert_eq!(s.commands_on_time + s.commands_waited, s.commands_due);
        assert_eq!(s.overruns, 0);
        assert!(s.valid);
        assert_eq!(r.state_digest(), lockstep_digest(&set, 600), "d = {d}: realtime on time = lockstep");
    }
}

#[test]
fn early_and_duplicate_answers_wait_in_the_buffer_and_count_once() {
    for d in 1..=3u64 {
        let set = [format!("rig.command_delay_ticks={d}")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let clock = MockClock::new();
        let (mut r, c) = rig(&set);
        // Every answer at once (early for d ≥ 2), three copies of each.
        let mut p = Scripted::new(&clock, c, Box::new(|_, _| Some(0)));
        p.copies = 3;
        let rep = run(&mut r, &mut p, LoopMode::Realtime, 400).unwrap();
        let s = &rep.status;
        assert_eq!(s.late_commands, 0);
        assert_eq!(s.commands_on_time, 400 - (d - 1));
        // Every sample sent was answered three times: two of each are duplicates (the last
        // samples' copies are still in flight when the run ends).
        let answered = 400 + 1 - p.pending.len() as u64 / 3;
        assert_eq!(s.duplicate_commands, 2 * answered, "d = {d}: {s:?}");
        assert_eq!(r.state_digest(), lockstep_digest(&set, 400), "d = {d}");
    }
}

#[test]
fn a_late_answer_is_counted_the_last_one_held_and_never_applied_afterwards() {
    for d in 1..=3u64 {
        let set = [format!("rig.command_delay_ticks={d}"), "rig.overload.on_invalid=\"continue\"".into()];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        let clock = MockClock::new();
        let (mut r, c) = rig(&set);
        // Samples 100, 200, …, 500 are answered a period past their tick's wait; the rest at once.
        let mut p = Scripted::new(
            &clock,
            c,
            Box::new(move |k, _| Some(if k % 100 == 0 && k > 0 { (d + 1) * T } else { 0 })),
        );
        p.cost = Box::new(|_| 10_000);
        let rep = run(&mut r, &mut p, LoopMode::Realtime, 600).unwrap();
        let s = &rep.status;
        assert_eq!(s.late_commands, 5, "d = {d}: {s:?}");
        assert_eq!(s.late_arrivals, 5, "d = {d}: each came after its tick, and was dropped");
        assert_eq!(s.max_late_streak, 1);
        assert_eq!(rep.late_streaks.get(&1), Some(&5));
        assert!(s.valid, "one late answer at a time is within the policy");
        assert_ne!(r.state_digest(), lockstep_digest(&set, 600), "held commands changed the trajectory");
        // The held ticks are the only difference: the same run with those answers on time is
        // lockstep's.
        let (mut r2, c2) = rig(&set);
        let clock2 = MockClock::new();
        let mut p2 = Scripted::new(&clock2, c2, Box::new(|_, _| Some(0)));
        p2.cost = Box::new(|_| 10_000);
        run(&mut r2, &mut p2, LoopMode::Realtime, 600).unwrap();
        assert_eq!(r2.state_digest(), lockstep_digest(&set, 600));
    }
}

#[test]
fn arming_waits_for_the_first_answer_resends_the_sample_and_starts_the_run_there() {
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    // The controller comes up 0.25 s late: it ignores samples sent before then.
    let up_at = 250_000_000;
    let mut p = Scripted::new(&clock, c, Box::new(move |_, now| (now >= up_at).then_some(50_000)));
    let rep = run(&mut r, &mut p, LoopMode::Realtime, 100).unwrap();
    let sends = p.sends.borrow();
    // Sample 0 went out every 20 ms until answered, then the run began.
    let zeros = sends.iter().filter(|(k, _)| *k == 0).count();
    assert_eq!(zeros, 1 + 13, "sent at 0 and re-sent every 20 ms up to 260 ms: {zeros}");
    assert!(sends.iter().filter(|(k, _)| *k == 0).skip(1).all(|(_, rep)| *rep));
    assert_eq!(rep.status.armings, 1);
    assert_eq!(rep.status.late_commands, 0, "no tick ran before the controller answered");
    assert!(matches!(p.events.first(), Some(RigEvent::Armed { tick: 0, .. })), "{:?}", p.events.first());
    // The run's wall time starts at arming, not at the first send.
    assert!((rep.status.wall_s - 100.0 * T as f64 / 1e9).abs() < 2e-4, "{}", rep.status.wall_s);
}

#[test]
fn arming_with_a_controller_that_never_answers_fails_naming_it() {
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    let mut p = Scripted::new(&clock, c, Box::new(|_, _| None));
    let mut o = RunOptions::new(LoopMode::Realtime, 10_000.0);
    o.ticks = Some(10);
    o.arm_timeout_ns = 1_000_000_000;
    let e = runner::run(&mut r, &mut p, &clock, o).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, LoopError::NotArmed { tick: 0, .. }), "{e:?}");
    assert!(msg.contains("the scripted controller") && msg.contains("sample 0"), "{msg}");
    assert_eq!(r.ticks(), 0, "no tick ran");
    assert!((1.0..1.01).contains(&(clock.now_ns() as f64 / 1e9)), "gave up after the timeout");
}

#[test]
fn an_overrun_streak_past_the_startup_window_makes_the_run_invalid_and_stops_it() {
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    // Ticks 3000..3100 (0.3 s on) each take 1.5 periods.
    let mut p = Scripted::new(&clock, c, Box::new(|_, _| Some(0)));
    p.cost = Box::new(|k| if (3000..3100).contains(&k) { 150_000 } else { 10_000 });
    let rep = run(&mut r, &mut p, LoopMode::Realtime, 5000).unwrap();
    let s = &rep.status;
    assert!(!s.valid);
    assert_eq!(s.invalid_reason.as_deref(), Some("20 overruns in a row (limit 20)"));
    assert_eq!(s.ticks, 3019, "stopped at the tick that made it invalid");
    assert_eq!(s.overruns, 20);
    let ev: Vec<_> = p.events.iter().filter(|e| matches!(e, RigEvent::RunInvalid { .. })).collect();
    assert_eq!(ev.len(), 1, "one event");
}

#[test]
fn the_startup_window_tolerates_overruns_and_late_answers() {
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    // Within the first 0.2 s: 100 overruns in a row and 30 late answers in a row.
    let mut p =
        Scripted::new(&clock, c, Box::new(|k, _| Some(if (500..530).contains(&k) { 10 * T } else { 0 })));
    p.cost = Box::new(|k| if (1000..1100).contains(&k) { 150_000 } else { 10_000 });
    let rep = run(&mut r, &mut p, LoopMode::Realtime, 2500).unwrap();
    let s = &rep.status;
    assert!(s.valid, "{:?}", s.invalid_reason);
    assert_eq!(s.ticks, 2500);
    assert_eq!(s.overruns, 100);
    assert!(s.late_commands >= 30, "{s:?}");
    // The same late streak after the window is judged.
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    let mut p =
        Scripted::new(&clock, c, Box::new(|k, _| Some(if (2500..2530).contains(&k) { 10 * T } else { 0 })));
    p.cost = Box::new(|_| 10_000);
    let rep = run(&mut r, &mut p, LoopMode::Realtime, 5000).unwrap();
    assert_eq!(
        rep.status.invalid_reason.as_deref(),
        Some("11 late commands in a row: the command held 1.1 ms (limit 1.0 ms)")
    );
}

#[test]
fn late_answers_spread_out_trip_the_per_second_limit() {
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    // One late answer every 20 ticks (500 a second) from 0.3 s on: never two in a row.
    let mut p =
        Scripted::new(&clock, c, Box::new(|k, _| Some(if k >= 3000 && k % 20 == 0 { 5 * T } else { 0 })));
    p.cost = Box::new(|_| 10_000);
    let rep = run(&mut r, &mut p, LoopMode::Realtime, 10_000).unwrap();
    let s = &rep.status;
    assert_eq!(s.invalid_reason.as_deref(), Some("more than 200 late commands within one second"));
    assert_eq!(s.late_commands, 201, "the 201st within a second (2% of the ticks) trips it");
    assert_eq!(s.max_late_streak, 1);
}

#[test]
fn the_realtime_watchdog_counts_wall_time_and_lockstep_counts_ticks() {
    // The controller goes silent after sample 1000; from then on each tick takes 0.9 ms of wall
    // time (the machine is struggling). 2 ms of silence on the wall is three ticks, not twenty.
    let set = ["rig.overload.on_invalid=\"continue\""];
    let clock = MockClock::new();
    let (mut r, c) = rig(&set);
    let mut p = Scripted::new(&clock, c, Box::new(|k, _| (k <= 1000).then_some(0)));
    p.cost = Box::new(|k| if k > 1000 { 900_000 } else { 10_000 });
    run(&mut r, &mut p, LoopMode::Realtime, 1100).unwrap();
    let wd = p.events.iter().find_map(|e| match e {
        RigEvent::Watchdog { time_s, silent_s, .. } => Some((*time_s, *silent_s)),
        _ => None,
    });
    let (t, silent) = wd.expect("the watchdog fired");
    assert!(silent >= 0.002, "{silent}");
    // The last answer (to sample 1000) drove tick 1000 + d; silence from then on.
    let tick = (t * 1e4).round() as u64;
    let d = u64::from(r.cfg.command_delay_ticks);
    assert!((1000 + d..=1000 + d + 4).contains(&tick), "fired at tick {tick}: wall-time silence");

    // Lockstep: the same silence counts in ticks; it fires 20 ticks after the last answer.
    let clock = MockClock::new();
    let (mut r, c) = rig(&set);
    let mut p = Scripted::new(&clock, c, Box::new(|k, _| (k <= 1000).then_some(0)));
    p.cost = Box::new(|k| if k > 1000 { 900_000 } else { 10_000 });
    let mut o = RunOptions::new(LoopMode::Lockstep, 10_000.0);
    o.ticks = Some(1100);
    o.lockstep_timeout_ns = 1_000_000;
    let rep = runner::run(&mut r, &mut p, &clock, o).unwrap();
    let t = p.events.iter().find_map(|e| match e {
        RigEvent::Watchdog { time_s, .. } => Some(*time_s),
        _ => None,
    });
    let tick = (t.expect("the watchdog fired") * 1e4).round() as u64;
    let d = u64::from(r.cfg.command_delay_ticks);
    assert_eq!(tick, 1000 + d + 20 - 1, "20 ticks of silence after the last answer's tick");
    assert_eq!(rep.status.late_commands, 1100 - (1000 + d), "every later tick waited out its timeout");
    assert!(rep.status.valid, "lockstep never judges the wall");
}

#[test]
fn paced_mode_never_runs_ahead_of_the_wall_and_matches_lockstep() {
    for (speed, delay, expect_rtf) in [(1.0, 0, 1.0), (2.0, 0, 2.0), (1.0, 3 * T, 1.0 / 3.0)] {
        let clock = MockClock::new();
        let (mut r, c) = rig(&["rig.command_delay_ticks=1"]);
        let mut p = Scripted::new(&clock, c, Box::new(move |_, _| Some(delay)));
        let mut o = RunOptions::new(LoopMode::Paced, 10_000.0);
        o.ticks = Some(1000);
        o.speed = speed;
        let rep = runner::run(&mut r, &mut p, &clock, o).unwrap();
        let s = &rep.status;
        assert_eq!(s.late_commands, 0);
        let rtf = s.realtime_factor();
        assert!((rtf - expect_rtf).abs() < 0.01 * expect_rtf, "speed {speed}, delay {delay}: RTF {rtf}");
        assert_eq!(r.state_digest(), lockstep_digest(&["rig.command_delay_ticks=1"], 1000));
        if delay > 0 {
            // Waiting for the controller is nearly all of each tick.
            assert!(rep.controller_share_p50_pct > 99.0, "{}", rep.controller_share_p50_pct);
            assert!((s.controller_wait_s - 999.0 * 3e-4).abs() < 1e-3, "{}", s.controller_wait_s);
        }
    }
}

#[test]
fn answers_from_another_epoch_or_to_unsent_samples_are_refused_and_counted() {
    struct Odd<'a>(Scripted<'a>);
    impl EventSink for Odd<'_> {
        fn emit(&mut self, event: RigEvent) {
            self.0.emit(event);
        }
    }
    impl Port for Odd<'_> {
        fn expected(&self) -> String {
            self.0.expected()
        }
        fn send_sample(&mut self, obs: &Observation, epoch: u64, repeat: bool) {
            self.0.send_sample(obs, epoch, repeat);
            if let Some(a) = self.0.pending.last().copied() {
                // A stale copy and one for a sample not sent yet, with every answer.
                self.0.pending.push(Answer { epoch: epoch + 1, ..a });
                self.0.pending.push(Answer { tick: a.tick + 5, ..a });
            }
        }
        fn next_answer(&mut self, until_ns: u64) -> Option<Answer> {
            self.0.next_answer(until_ns)
        }
    }
    let clock = MockClock::new();
    let (mut r, c) = rig(&[]);
    let mut p = Odd(Scripted::new(&clock, c, Box::new(|_, _| Some(0))));
    let mut o = RunOptions::new(LoopMode::Lockstep, 10_000.0);
    o.ticks = Some(300);
    let rep = runner::run(&mut r, &mut p, &clock, o).unwrap();
    assert_eq!(rep.status.stale_commands, rep.status.unpublished_commands);
    assert!(rep.status.stale_commands >= 290, "{:?}", rep.status);
    assert_eq!(r.state_digest(), lockstep_digest(&[], 300), "none of them drove the plant");
}

#[test]
fn an_in_process_controller_keeps_the_same_contract() {
    // run_loop's controller answers at once: in every mode the trajectory is lockstep's.
    let reference = lockstep_digest(&[], 500);
    for mode in [LoopMode::Free, LoopMode::Realtime, LoopMode::Paced] {
        let (mut r, mut c) = rig(&[]);
        run_loop(&mut r, &mut c, &MockClock::new(), mode, 500, |_| {}).unwrap();
        assert_eq!(r.state_digest(), reference, "{mode:?}");
    }
    // The controller saw sample 0 first (arming), then every sample once.
    struct Count(ReferenceController, Vec<u64>);
    impl Controller for Count {
        fn step(&mut self, obs: &Observation) -> flywheel_hil::rig::controller::Command {
            self.1.push(obs.tick);
            self.0.step(obs)
        }
    }
    let (mut r, c) = rig(&[]);
    let mut k = Count(c, Vec::new());
    run_loop(&mut r, &mut k, &MockClock::new(), LoopMode::Lockstep, 50, |_| {}).unwrap();
    assert_eq!(k.1, (0..=50).collect::<Vec<_>>());
}
