//! Physics tests of the drop simulator: invariants, closed forms, and the energy balance.

use flywheel_hil::config;
use flywheel_hil::model::contact::{static_penetration_m, Friction};
use flywheel_hil::model::flywheel::{acc, ix, FlywheelModel, Modes, N, NQ};
use flywheel_hil::rig_params::RigParams;
use flywheel_hil::sim::drop::{initial_state, DropSim};
use flywheel_hil::sim::system::SystemIntegrator;
use nalgebra::{DMatrix, SymmetricEigen};

fn rig(overrides: &[&str]) -> RigParams {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let p = config::load(None, &o).expect("bundled config loads");
    config::with_case(&p, "I-3", &o).expect("case I-3")
}

/// A rig with nothing touching: huge clearances, no gravity, no unbalance, no side load.
/// A Table 4 case of the bundled rig, changed by `edit` after the case is applied, dropped to the
/// end of its run.
fn drop_case(case: &str, edit: impl FnOnce(&mut RigParams)) -> flywheel_hil::sim::drop::DropResult {
    let mut p = config::with_case(&config::load(None, &[]).unwrap(), case, &[]).unwrap();
    edit(&mut p);
    DropSim::new(p.drop_params()).unwrap().run_pis().unwrap()
}

fn free_rig(extra: &[&str]) -> RigParams {
    let mut o = vec![
        "scenario.gravity_m_s2=0",
        "motor.unbalance_eccentricity_m=0",
        "flywheel.unbalance_eccentricity_m=0",
        "scenario.initial_radial_velocity_m_s=0",
        "integrator.rtol=1e-10",
        "integrator.atol_position_m=1e-14",
        "integrator.atol_angle_rad=1e-14",
        "integrator.atol_velocity_m_s=1e-12",
        "integrator.atol_rate_rad_s=1e-10",
    ];
    o.extend_from_slice(extra);
    rig(&o)
}

fn no_damping_no_cross() -> Vec<&'static str> {
    let mut v = Vec::new();
    for body in ["motor", "flywheel"] {
        for k in [
            "ct_x_n_s_per_m",
            "ct_y_n_s_per_m",
            "cr_x_n_m_s_per_rad",
            "cr_y_n_m_s_per_rad",
            "axial_damping_n_s_per_m",
            "kt_xy_n_per_m",
            "kt_yx_n_per_m",
            "kr_xy_n_m_per_rad",
            "kr_yx_n_m_per_rad",
        ] {
            v.push(Box::leak(format!("{body}.hub.{k}=0").into_boxed_str()) as &str);
        }
    }
    v
}

/// Transverse angular momentum of rotor, motor and flywheel about the origin, linearised:
/// H = I_t θ̇ + I_p ω (θy, −θx) + r × m v.
fn angular_momentum(p: &RigParams, y: &[f64; N]) -> [f64; 2] {
    let v = NQ;
    let w = y[v + ix::PHR];
    let mut h = [0.0; 2];
    let bodies = [
        (0usize, p.rotor.mass_kg, p.rotor.transverse_moi_kg_m2, p.rotor.polar_moi_kg_m2, 0.0),
        (
            ix::MOTOR,
            p.motor.mass_kg,
            p.motor.transverse_moi_kg_m2,
            p.motor.polar_moi_kg_m2,
            p.motor.axial_offset_m,
        ),
        (
            ix::FLYWHEEL,
            p.flywheel.mass_kg,
            p.flywheel.transverse_moi_kg_m2,
            p.flywheel.polar_moi_kg_m2,
            p.flywheel.axial_offset_m,
        ),
    ];
    for (base, m, it, ip, z) in bodies {
        h[0] += it * y[v + base + 3] + ip * w * y[base + 4] - m * z * y[v + base + 1];
        h[1] += it * y[v + base + 4] - ip * w * y[base + 3] + m * z * y[v + base];
    }
    h
}

#[test]
fn torque_free_spinning_body_conserves_angular_momentum_and_energy() {
    let mut o = no_damping_no_cross();
    // Clearances far beyond any motion (the bore widens with the clearance so the journal
    // radius stays bore − clearance).
    o.extend([
        "catcher.radial_clearance_m=0.01",
        "catcher.bore_radius_m=0.018246",
        "catcher.axial_clearance_m=0.01",
    ]);
    let p = free_rig(&o);
    let mut y0 = initial_state(&p.drop_params());
    // Tilt the rotor and nudge the bodies: a nutating, precessing, translating assembly.
    y0[NQ + ix::TXR] = 0.2;
    y0[NQ + ix::TYR] = -0.1;
    y0[NQ + ix::MOTOR + 3] = 0.5;
    y0[NQ + ix::FLYWHEEL] = 0.01;
    y0[NQ + ix::FLYWHEEL + 4] = -0.2;
    let mut model = FlywheelModel::new(p.model_params()).unwrap();
    let e0 = model.energy(&y0).total_j();
    let h0 = angular_momentum(&p, &y0);
    let mut it = SystemIntegrator::new(&mut model, 0.0, y0, Modes::free(), p.integrator, 1e-6);
    it.advance_to(&mut model, 0.05, |_, _| {}).unwrap();
    let y = it.y;
    assert!(it.stats.events == 0, "nothing may touch in this test");
    let e1 = model.energy(&y).total_j();
    let h1 = angular_momentum(&p, &y);
    // Transverse kinetic + elastic energy is small beside the spin energy: compare the
    // non-spin part so the check is not diluted.
    let spin_ke = 0.5 * p.rotor.system_polar_moi_kg_m2 * y[NQ + ix::PHR].powi(2);
    let e_tr0 = e0 - spin_ke;
    let e_tr1 = e1 - spin_ke;
    assert!(e_tr0 > 1e-3, "test needs transverse energy, has {e_tr0}");
    assert!((e_tr1 - e_tr0).abs() < 1e-7 * e_tr0, "energy {e_tr0} -> {e_tr1}");
    let hn = h0[0].hypot(h0[1]);
    assert!(hn > 1e-6);
    for k in 0..2 {
        assert!((h1[k] - h0[k]).abs() < 1e-8 * hn, "H[{k}] {} -> {}", h0[k], h1[k]);
    }
    // The motion really happened: the rotor tilt has changed by much more than the tolerance.
    assert!(y[ix::TXR].abs() > 1e-6);
}

#[test]
fn free_vibration_frequencies_match_eigen_analysis() {
    // x–θy plane at standstill: dofs [x_r, θ_ry, x_m, θ_my, x_f, θ_fy].
    let mut o = no_damping_no_cross();
    o.extend([
        "scenario.initial_speed_rev_per_min=0",
        "catcher.radial_clearance_m=0.01",
        "catcher.bore_radius_m=0.018246",
        "catcher.axial_clearance_m=0.01",
    ]);
    let p = free_rig(&o);
    let mut m = DMatrix::<f64>::zeros(6, 6);
    let mut k = DMatrix::<f64>::zeros(6, 6);
    let diag = [
        p.rotor.mass_kg,
        p.rotor.transverse_moi_kg_m2,
        p.motor.mass_kg,
        p.motor.transverse_moi_kg_m2,
        p.flywheel.mass_kg,
        p.flywheel.transverse_moi_kg_m2,
    ];
    for i in 0..6 {
        m[(i, i)] = diag[i];
    }
    for (col, body) in [(2usize, &p.motor), (4usize, &p.flywheel)] {
        // Δx = x_b − x_r − d θ_ry and Δθ = θ_by − θ_ry, each a spring.
        let mut a = nalgebra::DVector::<f64>::zeros(6);
        a[0] = -1.0;
        a[1] = -body.axial_offset_m;
        a[col] = 1.0;
        k += body.hub.kt_xx_n_per_m * &a * a.transpose();
        let mut b = nalgebra::DVector::<f64>::zeros(6);
        b[1] = -1.0;
        b[col + 1] = 1.0;
        k += body.hub.kr_yy_n_m_per_rad * &b * b.transpose();
    }
    let mi =
        DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(6, diag.iter().map(|v| 1.0 / v.sqrt())));
    let eig = SymmetricEigen::new(&mi * &k * &mi);
    let map = [ix::XR, ix::TYR, ix::MOTOR, ix::MOTOR + 4, ix::FLYWHEEL, ix::FLYWHEEL + 4];
    let mut checked = 0;
    for mode in 0..6 {
        let w2 = eig.eigenvalues[mode];
        if w2 < 1.0 {
            continue; // rigid-body modes of the free assembly
        }
        let w = w2.sqrt();
        let shape = &mi * eig.eigenvectors.column(mode);
        let scale = 1e-6 / shape.amax();
        let mut y0 = [0.0; N];
        for (i, &q) in map.iter().enumerate() {
            y0[q] = shape[i] * scale;
        }
        let mut model = FlywheelModel::new(p.model_params()).unwrap();
        let mut it = SystemIntegrator::new(&mut model, 0.0, y0, Modes::free(), p.integrator, 1e-7);
        // In a pure mode every coordinate follows q(t) = q0 cos ωt.
        for frac in [0.3, 1.0, 2.7, 5.1] {
            let t = frac * std::f64::consts::TAU / w;
            it.advance_to(&mut model, t, |_, _| {}).unwrap();
            for (i, &q) in map.iter().enumerate() {
                let expect = y0[q] * (w * t).cos();
                assert!(
                    (it.y[q] - expect).abs() < 1e-4 * scale * shape.amax(),
                    "mode {mode} ({:.1} Hz) dof {i} at {frac} periods: {} vs {}",
                    w / std::f64::consts::TAU,
                    it.y[q],
                    expect
                );
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 4, "two hubs × (translation, tilt) elastic modes");
}

#[test]
fn static_hertz_contact_settles_at_eq2_penetration() {
    // A 600 N side load through the mass centre, no spin, no gravity: each catcher bearing
    // carries half of it at equilibrium (the CB planes made symmetric, the hubs carry nothing).
    let p = free_rig(&[
        "rotor.top_catcher_offset_m=0.1",
        "rotor.bottom_catcher_offset_m=0.1",
        "scenario.initial_speed_rev_per_min=0",
        "scenario.side_load_n=600",
        "scenario.duration_s=0.25",
        "integrator.rtol=1e-8",
    ]);
    assert_eq!(p.rotor.top_catcher_offset_m, p.rotor.bottom_catcher_offset_m);
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    sim.advance_to(0.25).unwrap();
    let _ = sim.sample();
    let d = *sim.model.diagnostics();
    let expect = static_penetration_m(p.contact.radial_stiffness_n_per_m_pow, p.contact.exponent, 300.0);
    for j in 0..2 {
        let c = &d.catcher[j];
        assert!((c.normal_force_n - 300.0).abs() < 0.5, "CB{j} force {}", c.normal_force_n);
        assert!(
            (c.penetration_m - expect).abs() < 2e-3 * expect,
            "CB{j} penetration {} vs Eq. 2 {}",
            c.penetration_m,
            expect
        );
    }
}

#[test]
fn energy_balance_over_a_whole_drop() {
    let p = rig(&[]);
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    let e0 = sim.model.energy(&sim.integrator.y);
    sim.advance_to(p.scenario.duration_s).unwrap();
    let y = sim.integrator.y;
    let e1 = sim.model.energy(&y);
    let lost = e0.total_j() - e1.total_j() + y[acc::EXTERNAL_WORK];
    let dissipated = y[acc::RUB[0]]
        + y[acc::RUB[1]]
        + y[acc::AXIAL_RUB]
        + y[acc::DRAG[0]]
        + y[acc::DRAG[1]]
        + y[acc::FILM]
        + y[acc::CONTACT_DAMPING]
        + y[acc::STRUCTURAL_DAMPING];
    eprintln!(
        "energy lost {lost:.4} J, dissipated {dissipated:.4} J, residual {:.2e}",
        (lost - dissipated) / lost
    );
    assert!(lost > 10.0, "a drop loses energy: {lost} J");
    assert!(
        (lost - dissipated).abs() < 1e-4 * lost,
        "energy lost {lost:.3} J vs dissipated {dissipated:.3} J (rub {:.3}, drag {:.3}, film {:.3}, contact {:.3}, structural {:.3})",
        y[acc::RUB[0]] + y[acc::RUB[1]],
        y[acc::DRAG[0]] + y[acc::DRAG[1]],
        y[acc::FILM],
        y[acc::CONTACT_DAMPING],
        y[acc::STRUCTURAL_DAMPING]
    );
}

#[test]
fn slipping_rotor_spins_up_free_race_until_it_rolls() {
    // The rotor pressed sideways against both catcher bearings at 40,000 rev/min, races at rest,
    // no drag torque: while the contact slips, the race's angular momentum is exactly the
    // friction's angular impulse, I_b ω_b = μd R_b ∫F_n dt; then it must roll at matched surface
    // speed. The bare rings' inertia, so that rolling comes within the run (the assembly's takes
    // ≈ 3 s under this load; the law is the same).
    let p = free_rig(&[
        "scenario.side_load_n=200",
        "integrator.rtol=1e-9",
        "losses.f0=0",
        "losses.f1_z=0",
        "catcher.race_spin_inertia=\"bare_ring\"",
    ]);
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    let (r_r, r_b, i_b) =
        (p.rotor.journal_radius_m, p.catcher.bore_radius_m, p.catcher.race_polar_moi_kg_m2());
    let mu = p.contact.mu_dynamic;
    let mut rolled_at = None;
    let mut slip_checks = 0;
    let mut t = 0.0;
    while t < 0.2 && rolled_at.is_none() {
        t += 2e-5;
        sim.advance_to(t).unwrap();
        let m = sim.integrator.modes;
        let y = sim.integrator.y;
        if m.radial_contact[0] && matches!(m.radial_friction[0], Friction::Slip(1)) && rolled_at.is_none() {
            let l_race = i_b * y[NQ + ix::SPIN[0]];
            let impulse = mu * r_b * y[acc::IMPULSE[0]];
            assert!(
                (l_race - impulse).abs() < 1e-5 * impulse.abs(),
                "t={t}: I_b ω_b {l_race} vs μd R_b ∫F_n {impulse}"
            );
            slip_checks += 1;
        }
        if m.radial_contact[0] && m.radial_friction[0] == Friction::Stick {
            rolled_at = Some(t);
        }
    }
    assert!(slip_checks > 10, "the contact must slip for a while first ({slip_checks} checks)");
    let t_roll = rolled_at.expect("the race must reach rolling");
    sim.advance_to(t_roll + 0.01).unwrap();
    let _ = sim.sample();
    let d = sim.model.diagnostics();
    assert_eq!(sim.integrator.modes.radial_friction[0], Friction::Stick, "still rolling 10 ms later");
    let rotor_surface = r_r * d.rotor_speed_rad_s;
    let race_surface = r_b * d.catcher[0].race_speed_rad_s;
    assert!(
        (rotor_surface - race_surface).abs() < 1e-3 * rotor_surface,
        "rolling: surface speeds {rotor_surface} vs {race_surface} (rolled at {t_roll} s)"
    );
    assert!(d.catcher[0].friction_force_n.abs() <= p.contact.mu_static * d.catcher[0].normal_force_n);
}

#[test]
fn same_inputs_give_bit_identical_runs() {
    let run = || {
        let p = rig(&["scenario.duration_s=0.05"]);
        let mut sim = DropSim::new(p.drop_params()).unwrap();
        let mut samples = Vec::new();
        let r = sim.run(4e-5, |s| samples.push(*s)).unwrap();
        (sim.integrator.y, samples, r.pis)
    };
    let (y1, s1, p1) = run();
    let (y2, s2, p2) = run();
    assert!(y1.iter().zip(&y2).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(s1.len(), s2.len());
    assert!(s1.iter().zip(&s2).all(|(a, b)| a == b));
    assert_eq!(serde_json::to_string(&p1).unwrap(), serde_json::to_string(&p2).unwrap());
}

#[test]
fn thermal_networks_conserve_the_drop_heat() {
    // Heat generated (rub, drag, film) = heat stored in the nodes + heat convected, over a drop.
    let p = rig(&[]);
    let mut sim = DropSim::new(p.drop_params()).unwrap();
    sim.advance_to(p.scenario.duration_s).unwrap();
    let y = sim.integrator.y;
    let generated = y[acc::RUB[0]]
        + y[acc::RUB[1]]
        + y[acc::AXIAL_RUB]
        + y[acc::DRAG[0]]
        + y[acc::DRAG[1]]
        + y[acc::FILM];
    let c = sim.model.thermal.heat_capacities_j_per_k();
    let mut stored = 0.0;
    for j in 0..2 {
        let t = FlywheelModel::temperatures(&y, j);
        stored += t.iter().zip(&c).map(|(t, c)| c * (t - p.scenario.initial_temperature_c)).sum::<f64>();
    }
    let convected = y[acc::CONVECTED];
    eprintln!("generated {generated:.4} J, stored {stored:.4} J, convected {convected:.6} J");
    assert!(generated > 50.0);
    assert!(
        (generated - stored - convected).abs() < 1e-3 * generated,
        "{generated} vs {stored} + {convected}"
    );
    // The bottom inner race heats up: rub heat goes half into it.
    let pis = sim.result().pis;
    assert!(pis.dt_inner_race_c > 0.5 && pis.dt_inner_lubricant_c > 0.0 && pis.dt_ball_c > 0.0);
}

/// The paper's central finding: above a friction level the rotor goes into the high-speed
/// backward whirl, with contact forces several times those of the reference case. The races'
/// long spin-up keeps the contact slipping, and the friction drives the whirl backward; at the
/// reference friction the whirl stays slow.
#[test]
fn friction_above_a_level_drives_the_high_speed_backward_whirl() {
    let run = |mu_d: f64| {
        drop_case("I-3", |p| {
            p.contact.mu_dynamic = mu_d;
            p.contact.mu_static = mu_d + 0.2;
        })
    };
    let (i3, rough) = (run(0.2), run(0.5));
    let whirl = |r: &flywheel_hil::sim::drop::DropResult| r.extras.peak_backward_whirl_rev_per_min;
    eprintln!(
        "μd 0.2: {:.0} N, {:.0} rev/min; μd 0.5: {:.0} N, {:.0} rev/min",
        i3.pis.peak_normal_force_n,
        whirl(&i3),
        rough.pis.peak_normal_force_n,
        whirl(&rough)
    );
    // Measured: μd 0.2 1190 N and −6,500 rev/min at its fastest; μd 0.5 25 kN, −21,400 rev/min.
    assert!(whirl(&i3) < 0.0 && whirl(&i3) > -8000.0, "I-3 whirls backward, slowly: {}", whirl(&i3));
    assert!(whirl(&rough) < -10_000.0, "μd 0.5 must whirl backward fast: {}", whirl(&rough));
    assert!(
        rough.pis.peak_normal_force_n > 4.0 * i3.pis.peak_normal_force_n,
        "whirl forces {} N against I-3's {} N",
        rough.pis.peak_normal_force_n,
        i3.pis.peak_normal_force_n
    );
}

/// The paper's danger, from both sides: high friction and thin damper oil start the high-speed
/// backward whirl. At Table 4's 30.5 cP, I-5's friction (μd 0.3) drives the journals through the
/// film to the cut-off (ε > 0.9) and onto their housings; with no film acting the races roll, the
/// drag through the rolling contacts keeps the backward whirl going to the end of the run, and the
/// rotor reaches the magnetic bearings' stators. I-4's friction (μd 0.25) does not get there. Thin
/// oil (5 cP) lets I-3's friction (μd 0.2) do it too. Measured (ε the lower of the two dampers'
/// largest): I-5 15.4 kN, PI 3 −0.020 mm, −5,340 rev/min at the end, ε 1.33 (the journals 42 µm
/// into the housing's 5e8 N/m stop); I-4 4.2 kN, +0.134 mm, ε 0.79; I-3 at 5 cP 28.5 kN, −0.162 mm,
/// −11,200 rev/min, ε 1.37; I-3 0.82 kN, ε 0.50.
#[test]
fn high_friction_and_thin_damper_oil_start_the_backward_whirl() {
    let eps = |r: &flywheel_hil::sim::drop::DropResult| {
        r.extras.max_eccentricity_ratio[0].min(r.extras.max_eccentricity_ratio[1])
    };
    let show = |name: &str, r: &flywheel_hil::sim::drop::DropResult| {
        eprintln!(
            "{name}: {:.0} N, gap {:.4} mm, final whirl {:.0} rev/min, ε {:.2}",
            r.pis.peak_normal_force_n,
            r.pis.min_mb_air_gap_mm,
            r.pis.final_whirl_rev_per_min,
            eps(r)
        );
    };
    let whirls = |name: &str, r: &flywheel_hil::sim::drop::DropResult| {
        show(name, r);
        assert!(eps(r) > 1.0, "{name}: both journals on their housings: ε {}", eps(r));
        assert!(
            r.pis.min_mb_air_gap_mm < 0.0,
            "{name}: the rotor reaches the stators: {}",
            r.pis.min_mb_air_gap_mm
        );
        assert!(
            r.pis.final_whirl_rev_per_min < -4000.0,
            "{name}: the whirl lasts: {}",
            r.pis.final_whirl_rev_per_min
        );
        assert!(r.pis.peak_normal_force_n > 10e3, "{name}: {} N", r.pis.peak_normal_force_n);
    };
    let holds = |name: &str, r: &flywheel_hil::sim::drop::DropResult| {
        show(name, r);
        assert!(eps(r) < 0.9, "{name}: the film holds the journals: ε {}", eps(r));
        assert!(r.pis.min_mb_air_gap_mm > 0.1, "{name}: clear of the stators: {}", r.pis.min_mb_air_gap_mm);
        assert!(r.pis.peak_normal_force_n < 5e3, "{name}: {} N", r.pis.peak_normal_force_n);
    };
    whirls("I-5", &drop_case("I-5", |_| {}));
    holds("I-4", &drop_case("I-4", |_| {}));
    whirls("I-3 at 5 cP", &drop_case("I-3", |p| p.sfd.viscosity_pa_s = 0.005));
    holds("I-3", &drop_case("I-3", |_| {}));
}
