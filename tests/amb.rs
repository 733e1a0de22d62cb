//! Physics tests for the AMB actuator model. Reference numbers marked "hand"
//! were computed independently (Python, from the textbook formulas with the
//! default parameters), not by this crate.

use flywheel_hil::model::amb::*;
use std::f64::consts::PI;

const SIDE_LOAD_N: f64 = 444.82; // paper Case IV, one axis
const WEIGHT_N: f64 = 31.75 * 9.80665; // rotor 2.39 + flywheel 26.71 + motor 2.65 kg

fn radial() -> AmbAxisParams {
    AmbParams::defaults().radial
}
fn axial() -> AmbAxisParams {
    AmbParams::defaults().axial
}
fn axes() -> [(&'static str, AmbAxisParams); 2] {
    [("radial", radial()), ("axial", axial())]
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

// ---------------------------------------------------------------- force law

#[test]
fn force_matches_hand_computation() {
    // (axis, x [m], i+ [A], i− [A], hand F [N]); the first six unsaturated.
    let cases = [
        ("radial", 0.1e-3, 5.0, 3.0, 438.28037053368763),
        ("radial", -0.2e-3, 2.0, 5.0, -890.0848795428897),
        ("radial", 0.0, 7.0, 1.0, 647.8288392151994),
        ("axial", 0.1e-3, 5.0, 3.0, 592.989068258655),
        ("axial", -0.2e-3, 2.0, 5.0, -1204.276164019274),
        ("axial", 0.0, 7.0, 1.0, 876.5061033637592),
        // Saturated: 6 A across 0.308 mm would be 1.224 T, capped at 1.2 T, so the
        // − magnet gives B_sat² A cos α / μ0 (uncapped hand value: −1293.95 N).
        ("radial", -0.2e-3, 2.0, 6.0, -1242.6322629676047),
        ("axial", -0.2e-3, 2.0, 6.0, -1681.2693365847779),
        // gap 0.208 mm at 8 A would be 2.42 T: capped at 1.2 T -> B_sat² A cos α / μ0.
        ("radial", 0.3e-3, 8.0, 0.0, 1270.42555179399),
    ];
    for (axis, x, ip, im, hand) in cases {
        let p = if axis == "radial" { radial() } else { axial() };
        let f = pair_force_n(&p, ip, im, x);
        assert!(rel(f, hand) < 1e-12, "{axis} x={x} i+={ip} i-={im}: {f} vs hand {hand}");
    }
    // Hand values of the constants themselves.
    assert!(rel(force_constant_n_m2_per_a2(&radial()), 3.4829437825673168e-06) < 1e-12);
    assert!(rel(force_constant_n_m2_per_a2(&axial()), 4.71238898038469e-06) < 1e-12);
}

#[test]
fn force_is_antisymmetric() {
    for (axis, p) in axes() {
        let g0 = p.nominal_gap_m;
        for &x in &[0.0, 0.05 * g0, -0.3 * g0, 0.7 * g0, 0.99 * g0, 1.5 * g0] {
            for &(ip, im) in &[(4.0, 4.0), (5.5, 2.5), (8.0, 0.0), (0.3, 7.1)] {
                let a = pair_force_n(&p, ip, im, x);
                let b = pair_force_n(&p, im, ip, -x);
                assert!(
                    (a + b).abs() <= 1e-12 * a.abs().max(1.0),
                    "{axis}: F({x},{ip},{im})={a}, F(-x,i-,i+)={b}"
                );
            }
        }
    }
}

#[test]
fn zero_force_at_centre_with_equal_currents_and_sign_conventions() {
    for (axis, p) in axes() {
        for &i in &[0.0, 1.0, 4.0, 8.0] {
            assert_eq!(pair_force_n(&p, i, i, 0.0), 0.0, "{axis} at {i} A");
        }
        // More + current pulls toward +; off-centre toward + with equal bias
        // pulls further toward + (negative mechanical stiffness).
        assert!(pair_force_n(&p, 5.0, 3.0, 0.0) > 0.0);
        assert!(pair_force_n(&p, 4.0, 4.0, 0.1e-3) > 0.0);
        assert!(pair_force_n(&p, 4.0, 4.0, -0.1e-3) < 0.0);
    }
    // The radial pole angle costs exactly cos 22.5° against an otherwise equal axial geometry.
    let r = radial();
    let a = AmbAxisParams { pole_angle_rad: 0.0, ..r.clone() };
    let ratio = pair_force_n(&r, 6.0, 2.0, 0.1e-3) / pair_force_n(&a, 6.0, 2.0, 0.1e-3);
    assert!(rel(ratio, (PI / 8.0).cos()) < 1e-12);
}

// --------------------------------------------------------------- linearised

#[test]
fn linearised_matches_hand_values() {
    // hand: k_i = 4 k i_b / g0², k_x = 4 k i_b² / g0³
    let r = linearised(&radial());
    assert!(rel(r.current_stiffness_n_per_a, 215.94294640506646) < 1e-12);
    assert!(rel(r.position_stiffness_n_per_m, 1700338.1606698146) < 1e-12);
    let a = linearised(&axial());
    assert!(rel(a.current_stiffness_n_per_a, 292.1687011212531) < 1e-12);
    assert!(rel(a.position_stiffness_n_per_m, 2300540.953710654) < 1e-12);
}

#[test]
fn finite_difference_derivatives_match_linearised() {
    for (axis, p) in axes() {
        let lin = linearised(&p);
        let ib = p.bias_current_a;
        let imax = p.max_coil_current_a;
        let force = |ic: f64, x: f64| {
            let (ip, im) = axis_currents(ib, ic, imax);
            pair_force_n(&p, ip, im, x)
        };
        let di = 1e-4; // A
        let dx = 1e-8; // m, 2e-5 of the gap
        let ki = (force(di, 0.0) - force(-di, 0.0)) / (2.0 * di);
        let kx = (force(0.0, dx) - force(0.0, -dx)) / (2.0 * dx);
        assert!(
            rel(ki, lin.current_stiffness_n_per_a) < 1e-4,
            "{axis} k_i fd {ki} vs {}",
            lin.current_stiffness_n_per_a
        );
        assert!(
            rel(kx, lin.position_stiffness_n_per_m) < 1e-4,
            "{axis} k_x fd {kx} vs {}",
            lin.position_stiffness_n_per_m
        );
    }
}

// ------------------------------------------------------------ load capacity

#[test]
fn load_capacity_meets_rig_requirements() {
    let p = AmbParams::defaults();
    // Max control current: i_c = i_b drives the + coil to max and the − coil to 0.
    for (axis, a, need) in [("radial", &p.radial, 1.5 * SIDE_LOAD_N), ("axial", &p.axial, 2.0 * WEIGHT_N)] {
        let (ip, im) =
            axis_currents(a.bias_current_a, a.max_coil_current_a - a.bias_current_a, a.max_coil_current_a);
        assert_eq!((ip, im), (a.max_coil_current_a, 0.0), "{axis}: bias is half of max");
        let f = pair_force_n(a, ip, im, 0.0);
        assert!(f >= need, "{axis}: capacity {f} N < required {need} N");
        assert_eq!(f, load_capacity_n(a));
        // And it is reached below saturation (the capacity is not a cap artefact).
        assert!(gap_flux_density_t(a, ip, a.nominal_gap_m) < a.saturation_flux_density_t);
    }
    // The axial bearing holds the weight at the centre with a modest control current.
    let a = &p.axial;
    let ic = WEIGHT_N / linearised(a).current_stiffness_n_per_a;
    assert!(ic < 0.3 * a.bias_current_a, "weight needs {ic} A");
    let (ip, im) = axis_currents(a.bias_current_a, ic, a.max_coil_current_a);
    assert!(rel(pair_force_n(a, ip, im, 0.0), WEIGHT_N) < 1e-12, "k_i is exact in i_c at x = 0");
}

// --------------------------------------------------------------- saturation

#[test]
fn force_saturates_at_tiny_gap() {
    for (axis, p) in axes() {
        let g0 = p.nominal_gap_m;
        let imax = p.max_coil_current_a;
        let cap = saturation_force_n(&p);
        let bs = p.saturation_flux_density_t;
        // hand: B_sat² A cos α / μ0
        let hand = bs * bs * p.pole_face_area_m2 * p.pole_angle_rad.cos() / (4e-7 * PI);
        assert!(rel(cap, hand) < 1e-12);
        for &x in &[g0 - 1e-9, g0, 2.0 * g0, f64::INFINITY] {
            let f = pair_force_n(&p, imax, 0.0, x);
            assert!(f.is_finite(), "{axis} x={x}: {f}");
            assert!(f <= cap * (1.0 + 1e-12), "{axis} x={x}: {f} above cap {cap}");
            assert!(f >= 0.999 * cap, "{axis} x={x}: saturated magnet should give the cap, got {f}");
            // Without the cap the law would give k (i/g_min)², orders larger.
            let uncapped = force_constant_n_m2_per_a2(&p) * (imax / min_gap_m(&p)).powi(2);
            assert!(uncapped > 100.0 * cap);
            // Mirror image, and the NaN guard.
            assert!(pair_force_n(&p, 0.0, imax, -x).is_finite());
        }
        assert!(pair_force_n(&p, imax, imax, f64::NAN).is_finite());
        assert!(gap_flux_density_t(&p, imax, 0.0) <= bs);
    }
}

// ------------------------------------------------------------------- coil

#[test]
fn inductance_matches_hand_values() {
    let p = radial();
    assert!(rel(coil_inductance_h(&p, p.nominal_gap_m), 0.01584217001695965) < 1e-12);
    assert!(rel(coil_inductance_h(&axial(), 0.508e-3), 0.01955271252119957) < 1e-12);
    // 1/g law for the gap part.
    let lg = |g: f64| coil_inductance_h(&p, g) - p.leakage_inductance_h;
    assert!(rel(lg(2.0 * p.nominal_gap_m), 0.5 * lg(p.nominal_gap_m)) < 1e-12);
    assert!(coil_inductance_h(&p, 0.0).is_finite());
}

#[allow(clippy::too_many_arguments)]
/// Time at which `state` first reaches `target` (linear interpolation), or None.
fn crossing_time(
    p: &AmbAxisParams,
    i0: f64,
    reference: f64,
    gap: f64,
    mode: AmplifierMode,
    target: f64,
    dt: f64,
    t_end: f64,
) -> Option<f64> {
    let mut s = CoilState { current_a: i0 };
    let rising = target > i0;
    let mut t = 0.0;
    while t < t_end {
        let prev = s.current_a;
        step_coil(p, &mut s, reference, gap, dt, mode);
        t += dt;
        let hit = if rising { s.current_a >= target } else { s.current_a <= target };
        if hit {
            return Some(t - dt + dt * (target - prev) / (s.current_a - prev));
        }
    }
    None
}

#[test]
fn small_step_reaches_63_percent_in_one_bandwidth_time_constant() {
    for (axis, p) in axes() {
        let ib = p.bias_current_a;
        let step = 0.2;
        // Not voltage-limited: the largest commanded voltage stays below supply.
        let v = amplifier_voltage_v(&p, ib, ib + step, AmplifierMode::Normal);
        assert!(v.abs() < 0.5 * p.supply_voltage_v, "{axis}: {v} V");
        let tau = 1.0 / (2.0 * PI * p.current_loop_bandwidth_hz);
        let t63 = crossing_time(
            &p,
            ib,
            ib + step,
            p.nominal_gap_m,
            AmplifierMode::Normal,
            ib + 0.632 * step,
            1e-7,
            1e-3,
        )
        .expect("never reached 63 %");
        assert!(rel(t63, tau) < 0.2, "{axis}: t63 {t63} vs {tau}");
        // The exact update makes it much tighter than the brief's 20 %.
        assert!(rel(t63, tau) < 0.01, "{axis}: t63 {t63} vs {tau}");
        // Settles to the reference with no steady-state error (R is fed forward).
        let mut s = CoilState { current_a: ib };
        for _ in 0..100 {
            step_coil(&p, &mut s, ib + step, p.nominal_gap_m, 1e-4, AmplifierMode::Normal);
        }
        assert!((s.current_a - (ib + step)).abs() < 1e-9);
    }
}

#[test]
fn loop_bandwidth_follows_the_gap_inductance() {
    // Opening the gap halves the gap inductance: the fixed-gain loop gets faster.
    let p = radial();
    let g = 2.0 * p.nominal_gap_m;
    let tau = coil_inductance_h(&p, g) / (current_loop_gain_v_per_a(&p) + p.coil_resistance_ohm);
    let t63 = crossing_time(&p, 4.0, 4.2, g, AmplifierMode::Normal, 4.0 + 0.632 * 0.2, 1e-7, 1e-3).unwrap();
    assert!(rel(t63, tau) < 0.01, "{t63} vs {tau}");
    assert!(t63 < 0.6 / (2.0 * PI * p.current_loop_bandwidth_hz));
}

#[test]
fn large_step_is_voltage_slew_limited() {
    for (axis, p) in axes() {
        let vs = p.supply_voltage_v;
        let l = coil_inductance_h(&p, p.nominal_gap_m);
        let imax = p.max_coil_current_a;
        let r = p.coil_resistance_ohm;
        // Up: 0 -> max. After 100 µs (well inside saturation) i ≈ V t / L;
        // exactly, the +Vs exponential toward Vs/R.
        let t = 1e-4;
        let mut s = CoilState { current_a: 0.0 };
        for _ in 0..100 {
            step_coil(&p, &mut s, imax, p.nominal_gap_m, 1e-6, AmplifierMode::Normal);
        }
        let slew = s.current_a / t;
        assert!(rel(slew, vs / l) < 0.01, "{axis}: slew {slew} vs V/L {}", vs / l);
        let exact = vs / r * (1.0 - (-t * r / l).exp());
        assert!(rel(s.current_a, exact) < 1e-9, "{axis}: {} vs {exact}", s.current_a);
        assert_eq!(amplifier_voltage_v(&p, s.current_a, imax, AmplifierMode::Normal), vs);
        // Far slower than the small-signal loop: 63 % takes several bandwidth time constants.
        let tau = 1.0 / (2.0 * PI * p.current_loop_bandwidth_hz);
        let t63 =
            crossing_time(&p, 0.0, imax, p.nominal_gap_m, AmplifierMode::Normal, 0.632 * imax, 1e-6, 0.1)
                .unwrap();
        assert!(t63 > 3.0 * tau, "{axis}: {t63}");
        assert!(rel(t63, 0.632 * imax * l / vs) < 0.03, "{axis}: {t63}");
        // Down: max -> 0 slews at −(Vs + R i)/L (the resistance helps here).
        let mut s = CoilState { current_a: imax };
        for _ in 0..100 {
            step_coil(&p, &mut s, 0.0, p.nominal_gap_m, 1e-6, AmplifierMode::Normal);
        }
        let slew = (imax - s.current_a) / t;
        assert!(rel(slew, vs / l) < 0.03, "{axis}: down slew {slew}");
        let exact = -vs / r + (imax + vs / r) * (-t * r / l).exp();
        assert!(rel(s.current_a, exact) < 1e-9, "{axis}: {} vs {exact}", s.current_a);
    }
}

#[test]
fn power_loss_decays_with_l_over_r() {
    for (axis, p) in axes() {
        for gap in [p.nominal_gap_m, 0.5 * p.nominal_gap_m] {
            let tau = coil_inductance_h(&p, gap) / p.coil_resistance_ohm;
            let i0 = 6.0;
            let mut s = CoilState { current_a: i0 };
            let dt = 1e-4;
            let n = (2.0 * tau / dt).round() as usize;
            for k in 1..=n {
                step_coil(&p, &mut s, 8.0, gap, dt, AmplifierMode::PowerLoss);
                let analytic = i0 * (-(k as f64) * dt / tau).exp();
                assert!(rel(s.current_a, analytic) < 0.01, "{axis} gap {gap} step {k}");
            }
            let t_e = crossing_time(
                &p,
                i0,
                8.0,
                gap,
                AmplifierMode::PowerLoss,
                i0 / std::f64::consts::E,
                1e-5,
                1.0,
            )
            .unwrap();
            assert!(rel(t_e, tau) < 0.01, "{axis}: 1/e time {t_e} vs L/R {tau}");
            assert_eq!(amplifier_voltage_v(&p, i0, 8.0, AmplifierMode::PowerLoss), 0.0);
        }
    }
}

#[test]
fn tripped_drops_to_zero_at_once() {
    for (_, p) in axes() {
        for dt in [1e-9, 1e-6, 1e-3] {
            let mut s = CoilState { current_a: 7.5 };
            step_coil(&p, &mut s, 8.0, p.nominal_gap_m, dt, AmplifierMode::Tripped);
            assert_eq!(s.current_a, 0.0);
        }
    }
}

#[test]
fn stuck_holds_its_voltage() {
    for (axis, p) in axes() {
        let g = p.nominal_gap_m;
        let l = coil_inductance_h(&p, g);
        let r = p.coil_resistance_ohm;
        // 1.2 V: V/R = 3 A, inside the range. Reference is ignored.
        let v = 1.2;
        let i0 = 6.0;
        let mode = AmplifierMode::Stuck { voltage_v: v };
        let mut s = CoilState { current_a: i0 };
        for k in 1..=200 {
            let reference = if k % 2 == 0 { 0.0 } else { 8.0 };
            step_coil(&p, &mut s, reference, g, 1e-3, mode);
            let t = k as f64 * 1e-3;
            let analytic = v / r + (i0 - v / r) * (-t * r / l).exp();
            assert!(rel(s.current_a, analytic) < 1e-9, "{axis} t={t}");
        }
        assert_eq!(amplifier_voltage_v(&p, s.current_a, 8.0, mode), v);
        // A stuck-high output beyond the bus gives the bus voltage: slope Vs/L, then the hardware limit.
        let mut s = CoilState { current_a: 0.0 };
        step_coil(&p, &mut s, 0.0, g, 1e-5, AmplifierMode::Stuck { voltage_v: 1e4 });
        assert!(rel(s.current_a / 1e-5, p.supply_voltage_v / l) < 0.01, "{axis}");
        for _ in 0..100 {
            step_coil(&p, &mut s, 0.0, g, 1e-3, AmplifierMode::Stuck { voltage_v: 1e4 });
        }
        assert_eq!(s.current_a, p.max_coil_current_a);
        // Stuck negative: current falls at V/L to zero and the diodes hold it there.
        let mut s = CoilState { current_a: 2.0 };
        step_coil(&p, &mut s, 8.0, g, 1e-5, AmplifierMode::Stuck { voltage_v: -100.0 });
        assert!(rel((2.0 - s.current_a) / 1e-5, (100.0 + r * 2.0) / l) < 0.01);
        for _ in 0..10 {
            step_coil(&p, &mut s, 8.0, g, 1e-3, AmplifierMode::Stuck { voltage_v: -100.0 });
            assert_eq!(s.current_a, 0.0);
        }
    }
}

#[test]
fn every_dt_is_stable_non_negative_and_step_size_independent() {
    for (axis, p) in axes() {
        let imax = p.max_coil_current_a;
        let g0 = p.nominal_gap_m;
        for dt in [1e-6_f64, 3e-6, 1e-5, 1e-4, 5e-4, 1e-3] {
            let mut s = CoilState { current_a: 0.0 };
            let steps = (0.2 / dt).round() as usize;
            for k in 0..steps {
                let t = k as f64 * dt;
                // Square wave between the rails with a gap wobble and mode changes.
                let reference = if ((t * 50.0) as u64).is_multiple_of(2) { imax } else { 0.0 };
                let gap = g0 * (1.0 + 0.8 * (2.0 * PI * 137.0 * t).sin());
                let mode = match ((t * 20.0) as u64) % 4 {
                    0 | 1 => AmplifierMode::Normal,
                    2 => AmplifierMode::PowerLoss,
                    _ => AmplifierMode::Stuck { voltage_v: -150.0 + 300.0 * (t * 7.0).fract() },
                };
                step_coil(&p, &mut s, reference, gap, dt, mode);
                assert!(
                    s.current_a.is_finite() && s.current_a >= 0.0 && s.current_a <= imax,
                    "{axis} dt={dt} t={t}: {}",
                    s.current_a
                );
            }
            // Converges to a held reference in Normal.
            for _ in 0..(0.05 / dt).round() as usize {
                step_coil(&p, &mut s, 3.0, g0, dt, AmplifierMode::Normal);
            }
            assert!((s.current_a - 3.0).abs() < 1e-6, "{axis} dt={dt}: {}", s.current_a);
        }
        // Exact update: one big step equals many small ones, for a large
        // (voltage-saturated) and a small step and in each mode.
        for (i0, reference, mode) in [
            (0.0, imax, AmplifierMode::Normal),
            (imax, 0.0, AmplifierMode::Normal),
            (4.0, 4.3, AmplifierMode::Normal),
            (6.0, 0.0, AmplifierMode::PowerLoss),
            (1.0, 0.0, AmplifierMode::Stuck { voltage_v: 2.0 }),
        ] {
            for total in [2e-4, 1e-3] {
                let mut big = CoilState { current_a: i0 };
                step_coil(&p, &mut big, reference, g0, total, mode);
                let mut small = CoilState { current_a: i0 };
                let n = (total / 1e-6).round() as usize;
                for _ in 0..n {
                    step_coil(&p, &mut small, reference, g0, total / n as f64, mode);
                }
                assert!(
                    (big.current_a - small.current_a).abs() < 1e-9,
                    "{axis} {mode:?} {total}: {} vs {}",
                    big.current_a,
                    small.current_a
                );
            }
        }
    }
}

#[test]
fn coil_guards_bad_inputs() {
    let p = radial();
    let mut s = CoilState { current_a: 3.0 };
    step_coil(&p, &mut s, 5.0, p.nominal_gap_m, 0.0, AmplifierMode::Normal);
    assert_eq!(s.current_a, 3.0);
    step_coil(&p, &mut s, 5.0, p.nominal_gap_m, f64::NAN, AmplifierMode::Normal);
    assert_eq!(s.current_a, 3.0);
    step_coil(&p, &mut s, f64::NAN, p.nominal_gap_m, 1e-3, AmplifierMode::Normal);
    assert!(s.current_a.is_finite() && s.current_a < 3.0, "NaN reference demands 0 A");
    let mut s = CoilState { current_a: 50.0 };
    step_coil(&p, &mut s, 100.0, 0.0, 1e-3, AmplifierMode::Normal);
    assert!(s.current_a <= p.max_coil_current_a);
    let mut s = CoilState { current_a: 2.0 };
    step_coil(&p, &mut s, 2.0, f64::INFINITY, 1e-3, AmplifierMode::Normal);
    assert!((s.current_a - 2.0).abs() < 1e-9);
}

// ----------------------------------------------------------- axis currents

#[test]
fn axis_currents_split_and_clamp() {
    assert_eq!(axis_currents(4.0, 1.5, 8.0), (5.5, 2.5));
    assert_eq!(axis_currents(4.0, -1.5, 8.0), (2.5, 5.5));
    assert_eq!(axis_currents(4.0, 6.0, 8.0), (8.0, 0.0));
    assert_eq!(axis_currents(4.0, -6.0, 8.0), (0.0, 8.0));
    assert_eq!(axis_currents(4.0, f64::NAN, 8.0), (0.0, 0.0));
}

// ------------------------------------------------------- params and serde

#[test]
fn defaults_validate_and_bad_fields_are_named() {
    AmbParams::defaults().validate().unwrap();
    type Edit = fn(&mut AmbAxisParams);
    let cases: [(Edit, &str); 14] = [
        (|a| a.nominal_gap_m = 0.0, "nominal_gap_m"),
        (|a| a.pole_face_area_m2 = f64::NAN, "pole_face_area_m2"),
        (|a| a.turns_per_coil = 0, "turns_per_coil"),
        (|a| a.pole_angle_rad = PI / 2.0, "pole_angle_rad"),
        (|a| a.bias_current_a = -1.0, "bias_current_a"),
        (|a| a.bias_current_a = 8.0, "bias_current_a"),
        (|a| a.turns_per_coil = 300, "bias_current_a"), // bias flux 1.48 T > B_sat
        (|a| a.max_coil_current_a = f64::INFINITY, "max_coil_current_a"),
        (|a| a.coil_resistance_ohm = 0.0, "coil_resistance_ohm"),
        (|a| a.leakage_inductance_h = -1e-3, "leakage_inductance_h"),
        (|a| a.supply_voltage_v = 3.0, "supply_voltage_v"), // < R i_max = 3.2 V
        (|a| a.current_loop_bandwidth_hz = 2.0, "current_loop_bandwidth_hz"), // below R/(2πL) ≈ 4 Hz
        (|a| a.current_loop_bandwidth_hz = -5.0, "current_loop_bandwidth_hz"),
        (|a| a.saturation_flux_density_t = 0.0, "saturation_flux_density_t"),
    ];
    for (edit, field) in cases {
        let mut p = AmbParams::defaults();
        edit(&mut p.axial);
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, format!("axial.{field}"));
        assert!(e.to_string().contains(&format!("axial.{field}")));
        let mut p = AmbParams::defaults();
        edit(&mut p.radial);
        assert_eq!(p.validate().unwrap_err().field, format!("radial.{field}"));
    }
}

#[test]
fn deserialize_rejects_unknown_fields() {
    use serde::de::value::{Error as DeError, MapDeserializer};
    use serde::Deserialize;
    let fields = [
        "nominal_gap_m",
        "pole_face_area_m2",
        "turns_per_coil",
        "pole_angle_rad",
        "bias_current_a",
        "max_coil_current_a",
        "coil_resistance_ohm",
        "leakage_inductance_h",
        "supply_voltage_v",
        "current_loop_bandwidth_hz",
        "saturation_flux_density_t",
    ];
    // Integer values are accepted by the f64 fields too; only the keys matter here.
    let ok: Vec<(&str, u32)> = fields.iter().map(|f| (*f, 1)).collect();
    let p = AmbAxisParams::deserialize(MapDeserializer::<_, DeError>::new(ok.clone().into_iter())).unwrap();
    assert_eq!(p.turns_per_coil, 1);
    let mut bad = ok.clone();
    bad.push(("bias_current_mA", 4));
    let e = AmbAxisParams::deserialize(MapDeserializer::<_, DeError>::new(bad.into_iter())).unwrap_err();
    assert!(e.to_string().contains("bias_current_mA"), "{e}");
    let missing = ok[1..].to_vec();
    assert!(AmbAxisParams::deserialize(MapDeserializer::<_, DeError>::new(missing.into_iter())).is_err());
}

/// The rig's precomputed pair law gives the bits of the two magnets' law, saturated or not, at
/// any gap (including past the minimum gap).
#[test]
fn pair_law_gives_the_bits_of_the_magnet_law() {
    for (axis, p) in axes() {
        let law = PairLaw::new(&p);
        let g0 = p.nominal_gap_m;
        for k in 0..400 {
            let t = k as f64 / 400.0;
            let x = (2.4 * t - 1.2) * g0;
            let (ip, im) =
                (p.max_coil_current_a * (1.3 * t).fract(), p.max_coil_current_a * (7.7 * t).fract());
            let direct = magnet_force_n(&p, ip, g0 - x) - magnet_force_n(&p, im, g0 + x);
            assert_eq!(law.force_n(ip, im, x).to_bits(), direct.to_bits(), "{axis}: x {x}, i {ip} {im}");
        }
    }
}
