//! The virtual rig, in lockstep with the reference controller and a mock clock.

use flywheel_hil::config;
use flywheel_hil::model::flywheel::amb_axis;
use flywheel_hil::rig::clock::{Clock, MockClock};
use flywheel_hil::rig::controller::{Command, Controller, Observation, ReferenceController};
use flywheel_hil::rig::faults::parse_fault;
use flywheel_hil::rig::{run_loop, LoopMode, Rig, RigEvent, WatchdogPolicy};
use flywheel_hil::sim::drop::DropSim;

fn load(extra: &[&str]) -> (flywheel_hil::rig_params::RigParams, flywheel_hil::rig::RigConfig) {
    let o: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    let (p, cfg) = config::load_rig(None, &o).unwrap();
    (config::with_case(&p, "I-3", &o).unwrap(), cfg)
}

fn rig(extra: &[&str]) -> (Rig, ReferenceController) {
    let (p, cfg) = load(extra);
    let ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    (Rig::new(p, cfg).unwrap(), ctl)
}

/// Runs `seconds` in lockstep; returns the events said meanwhile.
fn run(rig: &mut Rig, ctl: &mut ReferenceController, seconds: f64) -> Vec<RigEvent> {
    let ticks = (seconds * rig.cfg.tick_rate_hz).round() as u64;
    run_loop(rig, ctl, &MockClock::new(), LoopMode::Lockstep, ticks, |_| {}).unwrap().events
}

/// Drives a rig tick by tick with a controller, the answer to tick k applied at tick k+1.
struct Stepper {
    rig: Rig,
    ctl: ReferenceController,
    answer: Option<Command>,
    events: Vec<RigEvent>,
}

impl Stepper {
    fn new(extra: &[&str]) -> Self {
        let (rig, ctl) = rig(extra);
        Self { rig, ctl, answer: None, events: Vec::new() }
    }
    fn step(&mut self) -> Observation {
        let obs = *self.rig.tick(self.answer.as_ref(), &mut self.events).unwrap();
        self.answer = Some(self.ctl.step(&obs));
        obs
    }
}

#[test]
fn reference_controller_levitates_at_speed_for_two_seconds() {
    let (mut r, mut c) = rig(&[]);
    run(&mut r, &mut c, 2.0);
    let orbit = r.levitated_max_orbit_m();
    eprintln!("levitated orbit top {:.2} µm, bottom {:.2} µm", orbit[0] * 1e6, orbit[1] * 1e6);
    assert!(r.first_contact_s().is_none(), "touched down at {:?}", r.first_contact_s());
    let clearance = r.model.p.catcher.radial_clearance_m;
    // ≈ 46 µm: the flywheel's unbalance through its hub (config/rig.toml [flywheel.hub]).
    assert!(
        orbit[0] < 0.3 * clearance && orbit[1] < 0.3 * clearance,
        "orbit {orbit:?} vs clearance {clearance}"
    );
    // The unbalance makes a real orbit: not a rotor nailed to the centre.
    assert!(orbit[0] > 0.5e-6);
    let gt = r.ground_truth();
    assert!(
        (gt.sample.rotor_speed_rev_per_min - 40_000.0).abs() < 50.0,
        "speed {}",
        gt.sample.rotor_speed_rev_per_min
    );
    assert!(gt.probe_true_um[4].abs() < 20.0, "axial position {} µm", gt.probe_true_um[4]);
}

#[test]
fn bearing_failure_drops_the_rotor_like_the_offline_simulator() {
    let mut s = Stepper::new(&[]);
    let t_fail = 0.05;
    while s.rig.time_s() < t_fail - 1e-9 {
        s.step();
    }
    // The state at the instant of the failure, for the offline simulator.
    let (t0, y0, modes) = (s.rig.integrator.t, s.rig.integrator.y, s.rig.integrator.modes);
    let (fault, _) = parse_fault("mb:all:trip").unwrap();
    s.rig.inject(fault, None, &mut s.events).unwrap();
    let window = 0.03;
    while s.rig.time_s() < t_fail + window - 1e-9 {
        s.step();
    }
    let first = s.rig.first_contact_s().expect("the rotor must touch down");
    let delay = first - t_fail;
    // Axial free fall through 0.381 mm takes sqrt(2 c / g) = 8.8 ms; nothing can touch sooner
    // than the radial orbit allows, nor much later than the fall.
    assert!(delay > 1e-3 && delay < 0.012, "first contact {delay:.4} s after the failure");
    let (rig_pis, rig_extra) = s.rig.drop_tracker.as_ref().unwrap().finish();
    let z_rig = s.rig.integrator.y[flywheel_hil::model::flywheel::ix::ZR];

    let (mut p, _) = load(&[]);
    // The rig's film (its table by default) and integration method.
    p.sfd.model = s.rig.model.p.sfd.model;
    p.integrator.method = s.rig.integrator.method();
    let mut off = DropSim::from_state(p.drop_params(), t0, y0, modes, window).unwrap();
    off.advance_to(t0 + window).unwrap();
    let (off_pis, off_extra) = off.tracker.finish();
    let z_off = off.integrator.y[flywheel_hil::model::flywheel::ix::ZR];
    eprintln!(
        "rig: first contact {first:.6} s, peak axial {:.1} N, z {:.3} µm; offline: peak axial {:.1} N, z {:.3} µm",
        rig_extra.peak_axial_force_n,
        z_rig * 1e6,
        off_extra.peak_axial_force_n,
        z_off * 1e6
    );
    // Same physics from the same state (the rig restarts its integrator every tick, so the step
    // sequence differs): the landing on the bottom bearing and its impact agree.
    assert!(rig_extra.peak_axial_force_n > 100.0, "the rotor lands on the bottom bearing");
    assert!(
        (rig_extra.peak_axial_force_n - off_extra.peak_axial_force_n).abs()
            <= 0.02 * off_extra.peak_axial_force_n
    );
    assert!((z_rig - z_off).abs() < 0.5e-6, "axial position {z_rig} vs {z_off}");
    assert!((rig_pis.min_mb_air_gap_mm - off_pis.min_mb_air_gap_mm).abs() < 0.002);
}

#[test]
fn side_load_command_shifts_the_rotor_as_the_actuator_predicts() {
    let mut s = Stepper::new(&[]);
    for _ in 0..2000 {
        s.step();
    }
    let before = s.rig.ground_truth().probe_true_um;
    // 100 N on x at each radial bearing: the planes sit symmetric about the mass centre, so the
    // rotor translates without tilting (a tilt would settle with the slow gyroscopic precession).
    for spec in ["side_load:top:x:100", "side_load:bottom:x:100"] {
        let (fault, _) = parse_fault(spec).unwrap();
        s.rig.inject(fault, None, &mut s.events).unwrap();
    }
    for _ in 0..3000 {
        s.step();
    }
    let after = s.rig.ground_truth().probe_true_um;
    // The controller's static stiffness per axis is k_i K_p − k_x = 1.5e6 N/m: each bearing's
    // side of the rotor moves by F/k.
    let cfg = &s.rig.cfg;
    let lin = flywheel_hil::model::amb::linearised(&cfg.amb.radial);
    let k = lin.current_stiffness_n_per_a * cfg.controller.radial_kp_a_per_m - lin.position_stiffness_n_per_m;
    let expect_um = 100.0 / k * 1e6;
    let shift = after[0] - before[0];
    eprintln!("top-x shift {shift:.2} µm (expected {expect_um:.2}), bottom-x {:.2} µm", after[2] - before[2]);
    assert!((shift - expect_um).abs() < 0.15 * expect_um, "top-x shift {shift} µm vs {expect_um}");
    assert!((after[2] - before[2] - expect_um).abs() < 0.15 * expect_um, "bottom-x");
    assert!((after[1] - before[1]).abs() < 0.2 * expect_um, "y must not move");
}

#[test]
fn sensor_faults_change_outputs_not_the_ground_truth() {
    for spec in [
        "sensor:probe.top_x:offset=0.5",
        "sensor:probe.bottom_y:gain=1.2",
        "sensor:probe.axial:stuck=1.0",
        "sensor:probe.top_y:noise=0.2",
        "sensor:probe.top_x:dropout",
        "sensor:coil.top_x_pos:offset=0.3",
        "sensor:speed:offset=100",
    ] {
        let mut a = Stepper::new(&[]);
        let mut b = Stepper::new(&[]);
        for _ in 0..300 {
            a.step();
            b.step();
        }
        // Same commands into both for the faulted tick: the physics of that tick is the same.
        let (fault, _) = parse_fault(spec).unwrap();
        b.rig.inject(fault, None, &mut b.events).unwrap();
        let cmd = a.answer;
        let oa = *a.rig.tick(cmd.as_ref(), &mut a.events).unwrap();
        let ob = *b.rig.tick(cmd.as_ref(), &mut b.events).unwrap();
        let (ga, gb) = (a.rig.ground_truth(), b.rig.ground_truth());
        assert_eq!(ga.probe_true_um, gb.probe_true_um, "{spec}: truth moved");
        assert_eq!(ga.sample.rotor_speed_rev_per_min, gb.sample.rotor_speed_rev_per_min, "{spec}");
        let differs = oa.probe_v.iter().zip(&ob.probe_v).any(|(x, y)| x.to_bits() != y.to_bits())
            || oa
                .coil_current_a
                .iter()
                .flatten()
                .zip(ob.coil_current_a.iter().flatten())
                .any(|(x, y)| x != y)
            || oa.speed_rev_per_min != ob.speed_rev_per_min;
        assert!(differs, "{spec}: outputs unchanged");
    }
}

#[test]
fn silent_controller_trips_the_watchdog_and_its_policy_applies() {
    for policy in ["amplifiers_off", "hold_last"] {
        let set = format!("rig.watchdog_policy=\"{policy}\"");
        let (mut r, mut c) = rig(&[set.as_str()]);
        let (fault, at) = parse_fault("controller_loss@0.02").unwrap();
        r.inject(fault, at, &mut Vec::new()).unwrap();
        let events = run(&mut r, &mut c, 0.05);
        let wd: Vec<RigEvent> =
            events.iter().filter(|e| matches!(e, RigEvent::Watchdog { .. })).cloned().collect();
        assert_eq!(wd.len(), 1, "{policy}: one watchdog event");
        let RigEvent::Watchdog { time_s, silent_s, policy: p } = wd[0].clone() else { unreachable!() };
        assert!((silent_s - r.cfg.watchdog_timeout_s).abs() < 1.5 / r.cfg.tick_rate_hz, "{silent_s}");
        assert!((time_s - 0.02 - r.cfg.watchdog_timeout_s).abs() < 2.5 / r.cfg.tick_rate_hz, "{time_s}");
        let gt = r.ground_truth();
        match p {
            WatchdogPolicy::AmplifiersOff => {
                assert!(gt.coil_current_a.iter().flatten().all(|&i| i == 0.0), "amplifiers off");
                assert!(r.first_contact_s().is_some(), "without its bearings the rotor touches down");
            }
            WatchdogPolicy::HoldLast => {
                assert!(gt.coil_current_a[amb_axis::AXIAL][1] > 0.0, "last command held");
            }
        }
    }
}

#[test]
fn bad_commands_are_rejected_and_the_last_good_one_stays() {
    let mut s = Stepper::new(&[]);
    for _ in 0..500 {
        s.step();
    }
    // The command in force (applied at the last tick) and the one that answers it.
    let applied = s.rig.ground_truth().control_current_a;
    let mut bad = s.answer.unwrap();
    bad.control_current_a[0] = f64::NAN;
    s.rig.tick(Some(&bad), &mut s.events).unwrap();
    bad.control_current_a[0] = 1e6;
    s.rig.tick(Some(&bad), &mut s.events).unwrap();
    assert_eq!(s.rig.rejected_commands(), 2);
    assert_eq!(s.rig.ground_truth().control_current_a, applied, "the last good command stays in force");
    for _ in 0..2000 {
        s.step();
    }
    assert!(s.rig.first_contact_s().is_none(), "the loop goes on levitating");
}

#[test]
fn lockstep_runs_with_the_same_seed_are_bit_identical() {
    let trace = |seed: &str| {
        let mut s = Stepper::new(&[seed]);
        let (fault, at) = parse_fault("mb:top:power_loss@0.03").unwrap();
        s.rig.inject(fault, at, &mut s.events).unwrap();
        let mut out = Vec::new();
        for _ in 0..500 {
            let o = s.step();
            out.extend(o.probe_v.iter().map(|v| v.to_bits()));
        }
        (out, s.rig.integrator.y.map(f64::to_bits))
    };
    let (a, ya) = trace("rig.seed=7");
    let (b, yb) = trace("rig.seed=7");
    let (c, _) = trace("rig.seed=8");
    assert_eq!(a, b);
    assert_eq!(ya, yb);
    assert_ne!(a, c, "another seed gives other noise");
}

#[test]
fn lifts_off_from_rest_on_the_catcher_bearings() {
    let (mut r, mut c) = rig(&["rig.start=\"resting\""]);
    let z0 = r.ground_truth().probe_true_um[4];
    assert!(z0 > 300.0, "starts on the bottom bearing's face: z = {z0} µm");
    run(&mut r, &mut c, 0.5);
    let gt = r.ground_truth();
    eprintln!(
        "after lift-off: z {:.2} µm, x {:.2} µm, speed {:.0} rev/min",
        gt.probe_true_um[4], gt.probe_true_um[0], gt.sample.rotor_speed_rev_per_min
    );
    assert!(gt.probe_true_um[4].abs() < 10.0, "levitated axially: z = {} µm", gt.probe_true_um[4]);
    assert!(!gt.axial_contact && !gt.radial_contact[0] && !gt.radial_contact[1]);
    assert!(gt.sample.rotor_speed_rev_per_min > 0.0, "the motor starts spinning it up");
    // The orbit is taken from the lift-off: the levitated excursion at the catcher planes, not
    // zero (the start touches), and inside the clearance.
    let orbit = r.levitated_max_orbit_m();
    eprintln!("levitated orbit after lift-off: {:.2} / {:.2} µm", orbit[0] * 1e6, orbit[1] * 1e6);
    assert!(orbit[0] > 0.0 && orbit[1] > 0.0, "{orbit:?}");
    let clearance = r.model.p.catcher.radial_clearance_m;
    assert!(orbit[0] < clearance && orbit[1] < clearance, "{orbit:?}");
}

#[test]
fn realtime_pacing_counts_overruns_and_realigns() {
    let (mut r, mut c) = rig(&[]);
    // Fast ticks (each costing 10 µs of the mock clock): the loop waits for every 100 µs start
    // and never overruns; 50 ticks end 10 µs into the 50th period.
    let clock = MockClock::new();
    let s = run_loop(&mut r, &mut c, &clock, LoopMode::Realtime, 50, |_| clock.advance_ns(10_000))
        .unwrap()
        .report;
    assert_eq!(s.status.overruns, 0);
    assert_eq!(s.tet_percentile_us(0.5), 10.0);
    assert_eq!(clock.now_ns(), 49 * 100_000 + 10_000, "paced to the wall");
    // Slow ticks (150 µs each): every tick overruns, the schedule realigns to now, and the lag
    // stays at one tick's excess instead of growing.
    let clock = MockClock::new();
    let s = run_loop(&mut r, &mut c, &clock, LoopMode::Realtime, 50, |_| clock.advance_ns(150_000))
        .unwrap()
        .report;
    assert_eq!(s.status.overruns, 50);
    assert_eq!(s.status.max_lag_us, 50.0, "realigned after each overrun");
    assert_eq!(s.tet_percentile_us(0.99), 150.0);
    assert_eq!(clock.now_ns(), 50 * 150_000, "back to back, none skipped");
}

fn film_solves(r: &Rig) -> u64 {
    match &r.model.film {
        flywheel_hil::model::damper::FilmModel::FiniteElement(f) => f.solves,
        flywheel_hil::model::damper::FilmModel::Short(_) => panic!("the default film is the FE one"),
    }
}

#[test]
fn a_levitated_rotor_leaves_the_fe_films_at_rest_and_a_drop_wakes_them() {
    let (mut r, mut c) = rig(&[]);
    let (fault, at) = parse_fault("mb:all:power_loss@0.06").unwrap();
    r.inject(fault, at, &mut Vec::new()).unwrap();
    // The catcher bearings settle from their initial state, then nothing touches them.
    run(&mut r, &mut c, 0.02);
    let settled = film_solves(&r);
    run(&mut r, &mut c, 0.03);
    assert_eq!(film_solves(&r), settled, "no film solve while the journals are at rest");
    // The drop moves the journals: the interval and displacement rules apply again.
    run(&mut r, &mut c, 0.04);
    assert!(r.first_contact_s().is_some());
    let after = film_solves(&r) - settled;
    assert!(after > 50, "{after} film solves through the drop");
}

fn prepared_adoptions(r: &Rig) -> u64 {
    match &r.model.film {
        flywheel_hil::model::damper::FilmModel::FiniteElement(f) => {
            f.fe.iter().map(|fe| fe.counters().prepared_adoptions).sum()
        }
        flywheel_hil::model::damper::FilmModel::Short(_) => panic!("the default film is the FE one"),
    }
}

/// The FE film's next factor built on a thread of its own or a slice a tick gives the same bits
/// through a drop, whatever the thread's timing; and the drop's matrix updates do take them.
#[test]
fn film_factors_prepared_on_a_thread_or_a_slice_a_tick_give_the_same_bits() {
    let trace = |extra: &[&str]| {
        let mut s = Stepper::new(extra);
        let (fault, at) = parse_fault("mb:all:power_loss@0.005").unwrap();
        s.rig.inject(fault, at, &mut s.events).unwrap();
        let mut out = Vec::new();
        for _ in 0..600 {
            let o = s.step();
            out.extend(o.probe_v.iter().map(|v| v.to_bits()));
        }
        assert!(s.rig.first_contact_s().is_some(), "the rotor must have dropped");
        (out, s.rig.integrator.y.map(f64::to_bits), (prepared_adoptions(&s.rig), s.rig.film_threads()))
    };
    // The direct film (the rig's default is its table, which factorises nothing).
    let (a, ya, (na, threads_a)) = trace(&["rig.film_prepare_thread=true", "rig.film_table=false"]);
    let (b, yb, (nb, threads_b)) = trace(&["rig.film_prepare_thread=false", "rig.film_table=false"]);
    assert_eq!((threads_a, threads_b), (2, 0), "one preparing thread a damper, and none when off");
    assert!(na > 5, "{na} prepared factors taken");
    assert_eq!(na, nb);
    assert_eq!(a, b);
    assert_eq!(ya, yb);
}

/// The top damper's mean eccentricity ratio over 0.05–0.10 s after an all-bearing power loss.
fn whirl_eccentricity(extra: &[&str]) -> f64 {
    let mut s = Stepper::new(extra);
    let (fault, at) = parse_fault("mb:all:power_loss@0.005").unwrap();
    s.rig.inject(fault, at, &mut s.events).unwrap();
    let (mut sum, mut n) = (0.0, 0);
    while s.rig.time_s() < 0.105 - 1e-9 {
        s.step();
        if s.rig.time_s() > 0.055 {
            sum += s.rig.model.diagnostics().catcher[0].eccentricity_ratio;
            n += 1;
        }
    }
    sum / n as f64
}

/// Through a drop's whirl the dampers run at ε ≈ 0.7–0.8, where the held film's damping over
/// the outer race's mass is a real mode near −1e6 1/s (docs/integrator.md §1.3, §5.2). Fixed
/// Kutta–Merson steps of 12.5 µs are unstable on it, and the instability holds the damper
/// lower; the rig's IMEX pair, which takes that damping implicitly, keeps it where the adaptive
/// explicit method puts it, with fixed steps of the same 12.5 µs too.
#[test]
fn fixed_imex_steps_keep_the_dampers_whirl_where_fixed_explicit_steps_do_not() {
    // The bare-ring races: they roll within milliseconds and the rotor whirls on the dampers at
    // ε ≈ 0.7–0.8 in this window (with the assembly's inertia the races' slow spin-up holds the
    // top damper near 0.4 here, where the film's damping mode is too slow to tell the methods
    // apart).
    let rings = ["catcher.race_spin_inertia=\"bare_ring\""];
    let with = |extra: &[&'static str]| [&rings[..], extra].concat();
    let adaptive = whirl_eccentricity(&with(&["rig.integrator_method=kutta_merson4"]));
    let imex_fixed = whirl_eccentricity(&with(&["rig.steps_per_tick=8"]));
    let explicit_fixed =
        whirl_eccentricity(&with(&["rig.integrator_method=kutta_merson4", "rig.steps_per_tick=8"]));
    eprintln!("top damper ε: adaptive {adaptive:.3}, IMEX fixed {imex_fixed:.3}, explicit fixed {explicit_fixed:.3}");
    assert!(adaptive > 0.5, "the whirl loads the damper: ε {adaptive}");
    assert!((imex_fixed - adaptive).abs() < 0.05 * adaptive, "IMEX fixed {imex_fixed} vs {adaptive}");
    assert!(explicit_fixed < 0.85 * adaptive, "explicit fixed {explicit_fixed} vs {adaptive}");
}

#[test]
fn the_reference_controller_holds_the_rotor_a_tick_either_side_of_the_default_delay() {
    // Tuned for d = 3 (config/rig.toml); d = 2 and 4 must hold too, so that a controller a tick
    // faster or slower than the contract's default still levitates.
    let (_, cfg) = load(&[]);
    assert_eq!(cfg.command_delay_ticks, 3, "the default the tuning is for");
    for d in [2, 3, 4] {
        let set = format!("rig.command_delay_ticks={d}");
        let (mut r, mut c) = rig(&[set.as_str()]);
        run(&mut r, &mut c, 0.5);
        let o = r.levitated_max_orbit_m();
        assert!(r.first_contact_s().is_none(), "d = {d}: touched down");
        // ≈ 46 µm at d = 3 (the flywheel's unbalance through its hub); a tick either side
        // must not grow it by more than a quarter.
        assert!(o[0] < 75e-6 && o[1] < 75e-6, "d = {d}: orbit {o:?} m");
    }
}

/// The plant `describe` hands a controller is the plant the rig runs: each axis's k_i and k_x are
/// the force law's derivatives at the bias, and a positive control current pushes the rotor the
/// way the axis's `direction` says, its probe reading the displacement with the described sign,
/// offset and sensitivity.
#[test]
fn the_described_plant_is_the_rig_s_own_signs_gains_and_probes() {
    use flywheel_hil::model::amb;
    use flywheel_hil::transport::service::describe;
    let (p, cfg) = load(&[]);
    let d = describe("signs", "ctl", &p, &cfg);
    assert_eq!(d.axes.len(), amb_axis::COUNT);
    assert_eq!((d.command_delay_ticks, d.controller_id.as_str()), (cfg.command_delay_ticks, "ctl"));
    for (k, a) in d.axes.iter().enumerate() {
        let law = if k == amb_axis::AXIAL { &cfg.amb.axial } else { &cfg.amb.radial };
        let (ib, di, dx) = (law.bias_current_a, 1e-4, 1e-8);
        let ki = (amb::pair_force_n(law, ib + di, ib - di, 0.0)
            - amb::pair_force_n(law, ib - di, ib + di, 0.0))
            / (2.0 * di);
        let kx = (amb::pair_force_n(law, ib, ib, dx) - amb::pair_force_n(law, ib, ib, -dx)) / (2.0 * dx);
        assert!(
            (a.current_gain_n_per_a / ki - 1.0).abs() < 1e-6,
            "{}: {} vs {ki}",
            a.name,
            a.current_gain_n_per_a
        );
        assert!((a.negative_stiffness_n_per_m / kx - 1.0).abs() < 1e-6, "{}: {kx}", a.name);
        assert_eq!(a.probe, format!("probe.{}", a.name));
        eprintln!(
            "{}: k_i {:.1} N/A, k_x {:.3e} N/m",
            a.name, a.current_gain_n_per_a, a.negative_stiffness_n_per_m
        );
    }
    let sensor = |name: &str| d.signals.iter().find(|s| s.name == name).unwrap().clone();
    // Open loop from the centred start: 0.2 A more on one axis than the start's command, for 3 ms.
    let (mut base, _) = rig(&[]);
    let start = *base.observation();
    let hold = |r: &mut Rig, extra: Option<(usize, f64)>| {
        let mut c = Command::default();
        // The start's command: the weight's feed-forward on the axial axis.
        c.control_current_a[amb_axis::AXIAL] = -d.weight_n / d.axes[amb_axis::AXIAL].current_gain_n_per_a;
        if let Some((k, i)) = extra {
            c.control_current_a[k] += i;
        }
        let mut events = Vec::new();
        let mut obs = start;
        for _ in 0..30 {
            obs = *r.tick(Some(&c), &mut events).unwrap();
        }
        obs
    };
    let reference = hold(&mut base, None);
    for (k, a) in d.axes.iter().enumerate() {
        let (mut r, _) = rig(&[]);
        let pushed = hold(&mut r, Some((k, 0.2)));
        let s = sensor(&a.probe);
        let moved_m = (pushed.probe_v[k] - s.offset) / s.sensitivity
            - (reference.probe_v[k] - s.offset) / s.sensitivity;
        assert!(
            moved_m > 1e-7,
            "{} ({}): a positive current moved the probe reading by {moved_m:e} m",
            a.name,
            a.direction
        );
    }
    // The probes read at the described planes: the magnetic bearings' (not the catcher bearings').
    for k in 0..4 {
        assert_eq!(sensor(&d.axes[k].probe).plane_z_m, d.axes[k].plane_z_m);
    }
    assert!(
        d.catcher_plane_z_m[0] < 0.0 && d.catcher_plane_z_m[1] > 0.0,
        "top above, bottom below (+Z down)"
    );
}

/// The probes without noise: a probe's reading is then its offset plus sensitivity times the
/// true displacement, to the ADC's half LSB.
const QUIET: [&str; 2] =
    ["rig.sensors.radial_probe.noise_rms_v=0.0", "rig.sensors.axial_probe.noise_rms_v=0.0"];

/// Each probe's reading less what its sensor model makes of the true displacement [V].
fn beyond_the_sensor(s: &mut Stepper, obs: &Observation) -> [f64; amb_axis::COUNT] {
    let truth = s.rig.ground_truth().probe_true_um;
    let sensors = s.rig.cfg.sensors;
    std::array::from_fn(|k| {
        let p = if k == amb_axis::AXIAL { &sensors.axial_probe } else { &sensors.radial_probe };
        obs.probe_v[k] - (p.offset_v + p.sensitivity_v_per_m * truth[k] * 1e-6)
    })
}

#[test]
fn an_excitation_is_a_sine_at_rig_time_on_the_controller_s_probe_input_and_nothing_else() {
    let mut s = Stepper::new(&QUIET);
    for _ in 0..500 {
        s.step();
    }
    let lsb = s.rig.cfg.sensors.radial_probe.adc.lsb_v();
    let sensitivity = s.rig.cfg.sensors.radial_probe.sensitivity_v_per_m;
    let (fault, _) = parse_fault("excite:top_x:250:5e-6").unwrap();
    let id = s.rig.inject(fault, None, &mut s.events).unwrap();
    let mut peak = 0.0_f64;
    // 10 periods of 250 Hz.
    for _ in 0..400 {
        let obs = s.step();
        let d = beyond_the_sensor(&mut s, &obs);
        let e = sensitivity * 5e-6 * (std::f64::consts::TAU * 250.0 * obs.time_s).sin();
        assert!((d[amb_axis::TOP_X] - e).abs() <= lsb, "t {}: {} V vs {e} V", obs.time_s, d[amb_axis::TOP_X]);
        for k in [amb_axis::TOP_Y, amb_axis::BOTTOM_X, amb_axis::BOTTOM_Y, amb_axis::AXIAL] {
            assert!(d[k].abs() <= lsb, "axis {k} carries {} V at {}", d[k], obs.time_s);
        }
        peak = peak.max(d[amb_axis::TOP_X].abs());
    }
    assert!(peak > 0.95 * sensitivity * 5e-6, "the sine reaches its amplitude: {peak} V");
    assert!(s.rig.clear_fault(id, &mut s.events));
    for _ in 0..200 {
        let obs = s.step();
        let d = beyond_the_sensor(&mut s, &obs);
        assert!(d.iter().all(|v| v.abs() <= lsb), "t {}: {d:?} after clearing", obs.time_s);
    }
}

#[test]
fn an_excitation_is_listed_with_its_json_and_events_and_a_dropped_out_probe_stays_nan() {
    let mut s = Stepper::new(&[]);
    let (fault, at) = parse_fault("excite:bottom_y:120:2e-6@0.01").unwrap();
    let id = s.rig.inject(fault, at, &mut s.events).unwrap();
    let (dropout, dropout_at) = parse_fault("sensor:probe.bottom_y:dropout@0.02").unwrap();
    s.rig.inject(dropout, dropout_at, &mut s.events).unwrap();
    for _ in 0..300 {
        s.step();
    }
    let entry = s.rig.faults.list().iter().find(|e| e.id == id).unwrap();
    assert_eq!(entry.state, flywheel_hil::rig::faults::FaultState::Active);
    assert_eq!(
        serde_json::to_value(entry.fault).unwrap(),
        serde_json::json!({"type": "excitation", "axis": "bottom_y", "frequency_hz": 120.0, "amplitude_m": 2e-6})
    );
    assert!(s
        .events
        .iter()
        .any(|e| matches!(e, RigEvent::FaultActivated { id: i, time_s, .. } if *i == id && (*time_s - 0.01).abs() < 1e-9)));
    assert!(s.rig.observation().probe_v[amb_axis::BOTTOM_Y].is_nan(), "a dropped-out probe stays NaN");
}

#[test]
fn an_excitation_at_or_above_nyquist_or_one_too_many_is_refused_and_the_rig_runs_on() {
    let mut s = Stepper::new(&[]);
    for _ in 0..100 {
        s.step();
    }
    let nyquist = s.rig.cfg.tick_rate_hz / 2.0;
    for spec in [format!("excite:top_x:{nyquist}:5e-6"), "excite:axial:7000:5e-6@0.5".to_string()] {
        let (fault, at) = parse_fault(&spec).expect("it parses: only the rig knows its tick rate");
        let e = s.rig.inject(fault, at, &mut s.events).unwrap_err().to_string();
        assert!(e.contains("Nyquist frequency 5000 Hz") && e.contains("10000 Hz tick"), "{spec}: {e}");
    }
    assert!(s.rig.faults.list().is_empty() && s.events.is_empty(), "nothing registered, nothing said");
    for f in [100, 200, 300, 400] {
        let (fault, _) = parse_fault(&format!("excite:top_y:{f}:1e-6")).unwrap();
        s.rig.inject(fault, None, &mut s.events).unwrap();
    }
    let (fifth, _) = parse_fault("excite:top_y:500:1e-6").unwrap();
    let e = s.rig.inject(fifth, None, &mut s.events).unwrap_err().to_string();
    assert!(e.contains("top_y: the axis already carries 4 excitations"), "{e}");
    for _ in 0..1000 {
        s.step();
    }
    assert!(s.rig.first_contact_s().is_none(), "the rig runs on, levitated");
    assert_eq!(s.rig.active_fault_ids().count(), 4);
}

#[test]
fn the_rotor_stays_levitated_under_a_10_um_excitation_and_its_orbit_is_still_taken() {
    for (axis, f) in [("top_x", 20.0), ("bottom_y", 250.0), ("top_y", 1000.0), ("axial", 60.0)] {
        let (mut r, mut c) = rig(&[]);
        run(&mut r, &mut c, 0.05);
        let before = r.levitated_max_orbit_m();
        let (fault, _) = parse_fault(&format!("excite:{axis}:{f}:1e-5")).unwrap();
        r.inject(fault, None, &mut Vec::new()).unwrap();
        run(&mut r, &mut c, 0.2);
        let after = r.levitated_max_orbit_m();
        let clearance = r.model.p.catcher.radial_clearance_m;
        eprintln!(
            "{axis} {f} Hz: orbit top {:.1} → {:.1} µm, bottom {:.1} → {:.1} µm",
            before[0] * 1e6,
            after[0] * 1e6,
            before[1] * 1e6,
            after[1] * 1e6
        );
        assert!(r.first_contact_s().is_none(), "{axis} {f} Hz: touched down");
        assert!(after[0] < 0.5 * clearance && after[1] < 0.5 * clearance, "{axis} {f} Hz: {after:?}");
        if axis == "top_x" {
            // 20 Hz is near the closed loop's cylindrical rigid-body mode: the rotor answers the
            // sine several-fold, beyond the start's transient, and the rig still takes the orbit.
            assert!(after[0] > before[0] + 5e-6, "{f} Hz: orbit {before:?} → {after:?}");
        }
    }
}

/// The rig and the reference controller with the timing contract's delay, stepped in pairs: one
/// undisturbed, one whose due commands are missed (held) where `missed(tick)` says. Returns the
/// largest difference of the true rotor displacement at the probes between the two [m], over
/// `ticks` ticks after `settle` ticks.
fn held_command_deviation(settle: u64, ticks: u64, missed: &dyn Fn(u64) -> bool) -> f64 {
    let (mut a, mut ca) = rig(&[]);
    let (mut b, mut cb) = rig(&[]);
    let d = a.cfg.command_delay_ticks as usize;
    let mut qa: std::collections::VecDeque<Command> = std::collections::VecDeque::new();
    let mut qb = qa.clone();
    let mut worst = 0.0f64;
    let mut ev = Vec::new();
    for n in 1..=settle + ticks {
        let due_a = if qa.len() >= d { qa.pop_front() } else { None };
        let due_b = if qb.len() >= d { qb.pop_front() } else { None };
        let due_b = due_b.filter(|_| !(n > settle && missed(n - settle)));
        let oa = *a.tick(due_a.as_ref(), &mut ev).unwrap();
        let ob = *b.tick(due_b.as_ref(), &mut ev).unwrap();
        qa.push_back(ca.step(&oa));
        qb.push_back(cb.step(&ob));
        if n > settle {
            let (ta, tb) = (a.ground_truth(), b.ground_truth());
            for k in 0..amb_axis::COUNT {
                worst = worst.max((ta.probe_true_um[k] - tb.probe_true_um[k]).abs() * 1e-6);
            }
        }
        ev.clear();
    }
    worst
}

/// The overload policy's limits on late answers, from the plant (`[rig.overload]` in
/// `config/rig.toml` has the derivation): a command held as long as the policy lets a run stay
/// valid changes the rotor's motion at the probes by less than 5% of the catcher clearance,
/// whatever the phase of the hold against the unbalance; one held twice as long does not (the
/// limit is within a factor two of what the rotor tolerates); and late answers at the largest
/// share the policy allows, scattered, change it by less than a fifth of that.
#[test]
fn a_command_held_as_long_as_the_overload_policy_allows_changes_the_orbit_by_less_than_its_bound() {
    let (_, cfg) = load(&[]);
    let bound_m = 0.05 * load(&[]).0.catcher.radial_clearance_m;
    let allowed = u64::from(cfg.overload.late_in_a_row(cfg.tick_rate_hz)) - 1;
    let worst_hold = |n: u64, phases: u64| {
        (0..phases)
            .map(|phase| {
                let start = 1 + phase * 5;
                held_command_deviation(2000, 400, &|t| t >= start && t < start + n)
            })
            .fold(0.0f64, f64::max)
    };
    let at_limit = worst_hold(allowed, 12);
    let twice = worst_hold(2 * allowed, 6);
    let per_mille = (cfg.overload.max_late_fraction * 1000.0).round() as u64;
    let scattered =
        held_command_deviation(2000, 3000, &|t| (t.wrapping_mul(2_654_435_761) % 1000) < per_mille);
    eprintln!(
        "held {allowed} ticks: {:.2} µm; {} ticks: {:.2} µm; {per_mille}‰ scattered: {:.2} µm; bound {:.2} µm",
        at_limit * 1e6,
        2 * allowed,
        twice * 1e6,
        scattered * 1e6,
        bound_m * 1e6
    );
    assert!(at_limit < bound_m, "a hold at the limit moves the rotor {at_limit} m");
    assert!(twice > bound_m, "twice the limit is still harmless ({twice} m): the limit is needlessly tight");
    assert!(scattered < 0.2 * bound_m, "scattered late answers move the rotor {scattered} m");
}
