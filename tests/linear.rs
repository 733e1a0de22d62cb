#![allow(clippy::needless_range_loop)]
//! The linear plant against the nonlinear model it linearises, and the reference controller's
//! loop on it.

use flywheel_hil::config;
use flywheel_hil::linear::{modes, plant, reference_loop, DiscretePlant, LinearPlant};
use flywheel_hil::model::flywheel::{amb_axis, ix, Modes, N, NQ as NQ_FULL};
use flywheel_hil::rig::controller::{Controller, Observation, ReferenceController};
use flywheel_hil::rig::Rig;
use nalgebra::{Complex, DMatrix};

fn load(speed: f64) -> (flywheel_hil::rig_params::RigParams, flywheel_hil::rig::RigConfig) {
    let set = [format!("rig.motor.set_speed_rev_per_min={speed}")];
    config::load_rig(None, &set).unwrap()
}

/// The model's index of the linear plant's coordinate `i` (the model has the rotor's spin angle
/// between the rotor's block and the motor's).
fn model_index(i: usize) -> usize {
    if i < 5 {
        i
    } else {
        i + 1
    }
}

/// Finite differences of the nonlinear model's accelerations at the linear plant's operating
/// point: (∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂i_c), central, in the plant's coordinates.
fn finite_differences(speed: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, LinearPlant) {
    let (params, cfg) = load(speed);
    let lp = LinearPlant::new(&params, &cfg, speed).unwrap();
    let mut rig = Rig::new(params, cfg.clone()).unwrap();
    let mut y = rig.integrator.y;
    // Centred, still, spinning at the speed.
    for i in 0..plant::NQ {
        y[model_index(i)] = 0.0;
        y[NQ_FULL + model_index(i)] = 0.0;
    }
    y[NQ_FULL + ix::PHR] = lp.op.speed_rad_s;
    let bias: Vec<f64> =
        (0..amb_axis::COUNT)
            .map(|k| {
                if k == amb_axis::AXIAL {
                    cfg.amb.axial.bias_current_a
                } else {
                    cfg.amb.radial.bias_current_a
                }
            })
            .collect();
    let set_currents = |rig: &mut Rig, delta: &[f64]| {
        let a = rig.model.amb.as_mut().unwrap();
        for k in 0..amb_axis::COUNT {
            let ic = lp.op.control_current_a[k] + delta[k];
            a.coil_current_a[k] = [bias[k] + ic, bias[k] - ic];
        }
    };
    let acc = |rig: &mut Rig, y: &[f64; N]| -> Vec<f64> {
        let mut dy = [0.0; N];
        rig.model.eval(0.0, y, &Modes::free(), &mut dy);
        (0..plant::NQ).map(|i| dy[NQ_FULL + model_index(i)]).collect()
    };
    set_currents(&mut rig, &[0.0; 5]);
    let mut jq = DMatrix::zeros(plant::NQ, plant::NQ);
    let mut jv = DMatrix::zeros(plant::NQ, plant::NQ);
    for j in 0..plant::NQ {
        for (off, h, jm) in [(0, 1e-8, &mut jq), (NQ_FULL, 1e-6, &mut jv)] {
            let (mut yp, mut ym) = (y, y);
            yp[off + model_index(j)] += h;
            ym[off + model_index(j)] -= h;
            let (ap, am) = (acc(&mut rig, &yp), acc(&mut rig, &ym));
            for i in 0..plant::NQ {
                jm[(i, j)] = (ap[i] - am[i]) / (2.0 * h);
            }
        }
    }
    let mut ji = DMatrix::zeros(plant::NQ, amb_axis::COUNT);
    for k in 0..amb_axis::COUNT {
        let h = 1e-4;
        let mut d = [0.0; 5];
        d[k] = h;
        set_currents(&mut rig, &d);
        let ap = acc(&mut rig, &y);
        d[k] = -h;
        set_currents(&mut rig, &d);
        let am = acc(&mut rig, &y);
        for i in 0..plant::NQ {
            ji[(i, k)] = (ap[i] - am[i]) / (2.0 * h);
        }
    }
    (jq, jv, ji, lp)
}

/// Largest entry-wise difference relative to the largest entry of `want`'s column.
fn worst(got: &DMatrix<f64>, want: &DMatrix<f64>) -> f64 {
    let mut w: f64 = 0.0;
    for j in 0..want.ncols() {
        let scale = want.column(j).amax().max(got.column(j).amax()).max(1e-300);
        for i in 0..want.nrows() {
            w = w.max((got[(i, j)] - want[(i, j)]).abs() / scale);
        }
    }
    w
}

#[test]
fn the_linear_plant_is_the_nonlinear_model_s_jacobian_at_40000_rev_per_min() {
    let (jq, jv, ji, lp) = finite_differences(40_000.0);
    let n = plant::NQ;
    let aq = lp.a.view((n, 0), (n, n)).into_owned();
    let av = lp.a.view((n, n), (n, n)).into_owned();
    let ai = lp.a.view((n, 2 * n), (n, plant::NA)).into_owned();
    let (eq, ev, ei) = (worst(&aq, &jq), worst(&av, &jv), worst(&ai, &ji));
    eprintln!("relative differences: stiffness {eq:.2e}, damping+gyroscopic {ev:.2e}, current gain {ei:.2e}");
    assert!(eq < 1e-5 && ev < 1e-6 && ei < 1e-6, "{eq:e} {ev:e} {ei:e}");
    // The gyroscopic coupling is there and of the right sign: the flywheel's θ̈x answers −I_p Ω θ̇y / I_t.
    let fw = plant::FLYWHEEL;
    assert!(jv[(fw + plant::TX, fw + plant::TY)] < -1.0, "{}", jv[(fw + plant::TX, fw + plant::TY)]);

    // The eigenvalues of the plant assembled from the finite differences match the plant's own.
    let mut afd = lp.a.clone();
    afd.view_mut((n, 0), (n, n)).copy_from(&jq);
    afd.view_mut((n, n), (n, n)).copy_from(&jv);
    afd.view_mut((n, 2 * n), (n, plant::NA)).copy_from(&ji);
    let (mut e1, mut e2): (Vec<Complex<f64>>, Vec<Complex<f64>>) = (
        lp.a.clone().complex_eigenvalues().iter().copied().collect(),
        afd.complex_eigenvalues().iter().copied().collect(),
    );
    let key = |a: &Complex<f64>, b: &Complex<f64>| a.im.total_cmp(&b.im).then(a.re.total_cmp(&b.re));
    e1.sort_by(key);
    e2.sort_by(key);
    let mut worst_eig: f64 = 0.0;
    for (a, b) in e1.iter().zip(&e2) {
        worst_eig = worst_eig.max((a - b).norm() / a.norm().max(1.0));
    }
    eprintln!("eigenvalues: largest relative difference {worst_eig:.2e}");
    assert!(worst_eig < 1e-4, "{worst_eig}");
}

#[test]
fn at_rest_the_plant_has_no_gyroscopics_and_the_same_jacobian() {
    let (jq, jv, _, lp) = finite_differences(0.0);
    let n = plant::NQ;
    assert!(worst(&lp.a.view((n, 0), (n, n)).into_owned(), &jq) < 1e-5);
    assert!(worst(&lp.a.view((n, n), (n, n)).into_owned(), &jv) < 1e-6);
    let fw = plant::FLYWHEEL;
    assert_eq!(lp.a[(n + fw + plant::TX, n + fw + plant::TY)], 0.0);
}

#[test]
fn the_open_loop_plant_diverges_and_its_hub_modes_split_forward_and_backward_with_speed() {
    let (params, cfg) = load(40_000.0);
    let rest = LinearPlant::new(&params, &cfg, 0.0).unwrap();
    let spin = LinearPlant::new(&params, &cfg, 40_000.0).unwrap();
    let m0 = modes::continuous_modes(&rest.a, &rest.mech);
    let m1 = modes::continuous_modes(&spin.a, &spin.mech);
    // The negative stiffness: five unstable roots, the rigid body's translation and tilt in X and
    // Y and its axial motion on the bare magnets (a listed complex root stands for its pair; the
    // hubs' cross-coupling turns the radial ones slowly even at rest).
    let unstable = |m: &[modes::Mode]| {
        m.iter().filter(|m| m.real_per_s > 1.0).map(|m| if m.imag_rad_s > 0.0 { 2 } else { 1 }).sum::<usize>()
    };
    assert_eq!(unstable(&m0), 5, "{m0:#?}");
    // Spinning, the flywheel's gyroscopic moments hold the tilt (a slow precession instead of a
    // divergence): only the translations and the axial motion diverge.
    assert_eq!(unstable(&m1), 3, "{m1:#?}");
    let forward = m1.iter().filter(|m| m.whirl == modes::Whirl::Forward).count();
    let backward = m1.iter().filter(|m| m.whirl == modes::Whirl::Backward).count();
    assert!(forward >= 2 && backward >= 2, "forward {forward}, backward {backward}: {m1:#?}");
    // Spinning, the fastest forward mode is stiffened above any mode at rest (the flywheel's
    // nutation), and the slowest backward below.
    let top = |m: &[modes::Mode], w: Option<modes::Whirl>| {
        m.iter().filter(|x| w.is_none_or(|w| x.whirl == w)).map(|x| x.frequency_hz).fold(0.0, f64::max)
    };
    assert!(top(&m1, Some(modes::Whirl::Forward)) > top(&m0, None), "{m1:#?}");
}

#[test]
fn the_reference_controller_closes_a_stable_loop_at_rest_and_at_40000_rev_per_min() {
    for speed in [0.0, 40_000.0] {
        let (params, cfg) = load(speed);
        let (_, _, closed) = reference_loop(&params, &cfg, speed, cfg.command_delay_ticks).unwrap();
        let rho = modes::spectral_radius(&closed.a);
        eprintln!("{speed} rev/min, d = {}: spectral radius {rho:.6}", cfg.command_delay_ticks);
        assert!(rho < 1.0, "{speed} rev/min: {rho}");
    }
}

#[test]
fn a_delay_longer_than_the_controller_was_tuned_for_makes_the_loop_unstable() {
    // The controller's documentation: d = 1 to 4 levitate, d = 5 touches down.
    let (params, cfg) = load(40_000.0);
    let rho = |d: u32| modes::spectral_radius(&reference_loop(&params, &cfg, 40_000.0, d).unwrap().2.a);
    let radii: Vec<f64> = (1..=6).map(rho).collect();
    eprintln!("spectral radius for d = 1..6: {radii:?}");
    assert!(radii[..4].iter().all(|&r| r < 1.0), "{radii:?}");
    assert!(radii[5] > 1.0, "{radii:?}");
}

#[test]
fn the_reference_controller_s_linear_law_is_its_code() {
    let (_, cfg) = load(40_000.0);
    let mut ctl = ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz);
    let laws: Vec<_> = (0..5).map(|k| cfg.controller.axis_law(k, cfg.tick_rate_hz)).collect();
    let mut state = [[0.0f64; 3]; 5];
    let mut rng = 12345u64;
    let mut next = || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2
    };
    for tick in 0..2000u64 {
        // Sample 0 at the centre: the code's first derivative is then the law's.
        let w: [f64; 5] = std::array::from_fn(|_| if tick == 0 { 0.0 } else { next() });
        let obs = Observation {
            tick,
            probe_v: std::array::from_fn(|k| cfg.controller.probe_offset_v + w[k]),
            ..Default::default()
        };
        let cmd = ctl.step(&obs);
        for k in 0..5 {
            let l = &laws[k];
            let x = state[k];
            let out: f64 = (0..l.states).map(|i| l.c[i] * x[i]).sum::<f64>() + l.d * w[k];
            let mut nx = [0.0; 3];
            for i in 0..l.states {
                nx[i] = (0..l.states).map(|j| l.a[i][j] * x[j]).sum::<f64>() + l.b[i] * w[k];
            }
            state[k] = nx;
            let ff = if k == amb_axis::AXIAL { cfg.controller.axial_feedforward_a } else { 0.0 };
            let want =
                (out + ff).clamp(-cfg.controller.max_control_current_a, cfg.controller.max_control_current_a);
            assert!(
                (cmd.control_current_a[k] - want).abs() < 1e-9,
                "tick {tick} axis {k}: {} vs {want}",
                cmd.control_current_a[k]
            );
        }
    }
}

#[test]
fn the_tick_map_matches_the_continuous_plant_between_ticks() {
    // The tick map's mechanical block is the continuous plant's transition over a tick, e^(A T):
    // here against its Taylor series.
    let (params, cfg) = load(40_000.0);
    let lp = LinearPlant::new(&params, &cfg, 40_000.0).unwrap();
    let dp = DiscretePlant::new(&lp, cfg.tick_rate_hz, 1);
    let n = 2 * plant::NQ;
    let am = lp.a.view((0, 0), (n, n)).into_owned();
    let t = dp.dt_s;
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut phi = DMatrix::<f64>::identity(n, n);
    for k in 1..30 {
        term = &term * &am * (t / k as f64);
        phi += &term;
    }
    let got = dp.a.view((0, 0), (n, n)).into_owned();
    let w = worst(&got, &phi);
    assert!(w < 1e-9, "{w}");
    // Extra delay adds the register's states.
    let d3 = DiscretePlant::new(&lp, cfg.tick_rate_hz, 3);
    assert_eq!(d3.a.nrows(), dp.a.nrows() + 2 * plant::NA);
    assert_eq!(d3.states.len(), d3.a.nrows());
}

/// ISO 14839-3 on the in-process rig: the sensitivity measured with the rig's excitation through
/// the nonlinear plant agrees with the linear model's within 1 dB at every point of every axis,
/// the estimate is coherent, and the rotor stays levitated throughout.
#[test]
fn the_measured_sensitivity_of_the_reference_controller_is_the_linear_model_s_within_1_db() {
    use flywheel_hil::app::{sensitivity, RigSource};
    let dir = tempfile::tempdir().unwrap();
    let args = sensitivity::SensitivityArgs {
        axes: (0..5).collect(),
        from_hz: 20.0,
        to_hz: 2000.0,
        points: 12,
        amplitude_m: 5e-6,
        blocks: 4,
        predict_reference: true,
    };
    let doc = sensitivity::sensitivity_in_process(&RigSource::default(), &args, dir.path()).unwrap();
    assert_eq!(doc.axes.len(), 5);
    for a in &doc.axes {
        let worst = a.largest_difference_db.unwrap();
        eprintln!(
            "{}: peak {:.2} dB at {:.1} Hz, zone {}, largest difference {worst:.2} dB",
            a.measured.axis, a.measured.peak_db, a.measured.peak_hz, a.measured.zone
        );
        assert!(worst < 1.0, "{}: {worst} dB", a.measured.axis);
        assert_eq!(a.measured.points.len(), 12);
        assert!(a.measured.points.iter().all(|p| p.coherence > 0.95), "{:?}", a.measured.points);
        // The grade follows from the peak.
        assert_eq!(a.measured.zone, flywheel_hil::commission::zone(a.measured.peak_db));
    }
    let orbit = doc.levitated_max_orbit_um.unwrap();
    assert!(orbit[0] < 0.5 * 254.0 && orbit[1] < 0.5 * 254.0, "{orbit:?}");
    assert!(dir.path().join("sensitivity.png").exists());
}
