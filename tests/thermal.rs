//! Checks of the catcher-bearing thermal network against hand computations and analytic
//! solutions. Everything "by hand" here is re-derived from the paper's formulas (Table 1,
//! Eqs. 17-21) and the documented topology, not read back from the module.

use flywheel_hil::model::thermal::*;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Paper defaults with a fixed film coefficient (exponent 0), so the network is linear.
/// The geometry the worked literals of the formula tests were computed for: a 50-mm journal in a
/// 70-mm housing. Those tests check the formulas, which hold for any geometry; the rig's own
/// journal and housing come from `[sfd]` and `[thermal]` in the bundled config.
fn worked_geometry() -> ThermalParams {
    ThermalParams { journal_radius_m: 0.05, housing_outer_radius_m: 0.07, ..ThermalParams::paper_default() }
}

fn linear_params(h: f64) -> ThermalParams {
    let mut p = ThermalParams::paper_default();
    p.convection_exponent = 0.0;
    p.convection_coefficient_w_per_m2_k = h;
    p
}

/// Table 1 by hand for the default geometry (both rows lumped: w = 20 mm, n = 32 balls).
struct Hand {
    r_li: f64,
    r_le: f64,
    r_b: f64,
    r_i: f64,
    r_sr: f64,
    r_e: f64,
    r_j: f64,
    r_sf1: f64,
    r_sf2: f64,
    r_sa_cond: f64,
    a_end: f64,
    r_hr_cond: f64,
    a_r: f64,
    r_ha_cond: f64,
    a_a: f64,
}

fn hand(p: &ThermalParams) -> Hand {
    let rs = p.bore_diameter_m / 2.0;
    let rb = p.ball_diameter_m / 2.0;
    let ri = p.pitch_diameter_m / 2.0 - rb;
    let re = p.pitch_diameter_m / 2.0 + rb;
    let ro = p.outside_diameter_m / 2.0;
    let rj = p.journal_radius_m;
    let c = p.damper_clearance_m;
    let rhi = rj + c;
    let rh = p.housing_outer_radius_m;
    let lh = p.housing_length_m;
    let lj = p.journal_length_m;
    let w = 2.0 * p.width_per_row_m;
    let n = 32.0;
    let (kr, kb, kl, ks, kj, ksf, kh) = (
        p.race_conductivity_w_per_m_k,
        p.ball_conductivity_w_per_m_k,
        p.lubricant_conductivity_w_per_m_k,
        p.rotor_conductivity_w_per_m_k,
        p.journal_conductivity_w_per_m_k,
        p.damper_oil_conductivity_w_per_m_k,
        p.housing_conductivity_w_per_m_k,
    );
    Hand {
        r_li: rb / (kl * (2.0 * PI * ri * w - PI * n * rb * rb)),
        r_le: rb / (kl * (2.0 * PI * re * w - PI * n * rb * rb)),
        r_b: 1.0 / (n * kb * PI * rb),
        r_i: (ri / rs).ln() / (2.0 * PI * kr * w),
        r_sr: 1.0 / (PI * ks * w),
        r_e: (ro / re).ln() / (2.0 * PI * kr * w),
        r_j: (rj / ro).ln() / (2.0 * PI * kj * w),
        r_sf1: ((rj + c / 2.0) / rj).ln() / (2.0 * PI * ksf * lj),
        r_sf2: (rhi / (rj + c / 2.0)).ln() / (2.0 * PI * ksf * lj),
        r_sa_cond: p.rotor_end_length_m / (ks * PI * rs * rs),
        a_end: PI * rs * rs,
        r_hr_cond: (rh / rhi).ln() / (2.0 * PI * kh * lh),
        a_r: 2.0 * PI * rh * lh,
        r_ha_cond: lh / (2.0 * PI * kh * (rh * rh - rhi * rhi)),
        a_a: PI * (rh * rh - rhi * rhi),
    }
}

/// Conductance of conduction `r` in series with film `1/(h a)`.
fn series_film(r: f64, h: f64, a: f64) -> f64 {
    1.0 / (r + 1.0 / (h * a))
}

/// Dense conductance matrix of the documented chain with fixed film coefficient `h`.
fn dense_system(hd: &Hand, h: f64, contact: bool) -> DMatrix<f64> {
    let links = [
        (SHAFT, INNER_RACE, if contact { 1.0 / hd.r_sr } else { 0.0 }),
        (INNER_RACE, INNER_LUBRICANT, 1.0 / hd.r_i),
        (INNER_LUBRICANT, BALL, 1.0 / hd.r_b + 1.0 / hd.r_li),
        (BALL, OUTER_LUBRICANT, 1.0 / hd.r_b + 1.0 / hd.r_le),
        (OUTER_LUBRICANT, OUTER_RACE, 1.0 / hd.r_e),
        (OUTER_RACE, JOURNAL, 1.0 / hd.r_j),
        (JOURNAL, FILM, 1.0 / hd.r_sf1),
        (FILM, HOUSING, 1.0 / hd.r_sf2),
    ];
    let mut m = DMatrix::<f64>::zeros(NODES, NODES);
    for (a, b, g) in links {
        m[(a, a)] += g;
        m[(b, b)] += g;
        m[(a, b)] -= g;
        m[(b, a)] -= g;
    }
    m[(SHAFT, SHAFT)] += series_film(hd.r_sa_cond, h, hd.a_end);
    m[(HOUSING, HOUSING)] += series_film(hd.r_hr_cond, h, hd.a_r) + series_film(hd.r_ha_cond, h, hd.a_a);
    m
}

fn rk4_step(
    net: &ThermalNetwork,
    t: &mut [f64; NODES],
    amb: f64,
    inp: &HeatInputs,
    contact: bool,
    dt: f64,
) -> f64 {
    // Returns the convected energy over the step with the same RK4 weights (an augmented
    // state), so the energy balance is not polluted by a cruder quadrature.
    let mut k = [[0.0; NODES]; 4];
    let mut p = [0.0; 4];
    let mut stage = *t;
    for s in 0..4 {
        if s > 0 {
            let f = if s == 3 { 1.0 } else { 0.5 };
            for i in 0..NODES {
                stage[i] = t[i] + f * dt * k[s - 1][i];
            }
        }
        net.derivatives(&stage, amb, inp, contact, &mut k[s]);
        p[s] = net.convected_power_w(&stage, amb);
    }
    for i in 0..NODES {
        t[i] += dt / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
    dt / 6.0 * (p[0] + 2.0 * p[1] + 2.0 * p[2] + p[3])
}

// ---------------------------------------------------------------------------------------------

#[test]
fn resistances_follow_table1_with_both_rows_lumped() {
    let p = worked_geometry();
    let net = ThermalNetwork::new(&p).unwrap();
    let r = net.resistances();
    let hd = hand(&p);
    // Literal values (python, same formulas): r_b = 1.9845 mm, r_i = 13 - 1.9845 = 11.0155 mm,
    // r_e = 14.9845 mm, w = 20 mm, n = 32.
    // R_b = 1/(32 * 30 * pi * 1.9845e-3) = 1/5.985 = 0.16708 K/W
    // R_Li = 1.9845e-3 / (0.15 * (2 pi 0.0110155 * 0.02 - 32 pi 1.9845e-3^2))
    //      = 1.9845e-3 / (0.15 * (1.38425e-3 - 3.9591e-4)) = 13.386 K/W
    // R_Le = 1.9845e-3 / (0.15 * (1.88301e-3 - 3.9591e-4)) = 8.8966 K/W
    // R_i = ln(11.0155/8.5) / (2 pi 46 0.02) = 0.25925 / 5.7805 = 0.044847 K/W
    // R_sr = 1/(pi 45 0.02) = 0.35368 K/W
    // R_e = ln(17.5/14.9845) / 5.7805 = 0.026846 K/W
    // R_j = ln(50/17.5) / (2 pi 45 0.02) = 0.18565 K/W
    // R_sf1 = ln(1 + 63.5e-6/0.05) / (2 pi 0.13 0.025) = 0.062153 K/W
    // R_sa (conduction) = 0.02 / (45 pi 0.0085^2) = 1.9581 K/W
    let literal = [
        (r.r_b_k_per_w, 0.16708128, hd.r_b),
        (r.r_li_k_per_w, 13.386170, hd.r_li),
        (r.r_le_k_per_w, 8.8965536, hd.r_le),
        (r.r_i_k_per_w, 0.044846612, hd.r_i),
        (r.r_sr_k_per_w, 0.35367765, hd.r_sr),
        (r.r_e_k_per_w, 0.026846074, hd.r_e),
        (r.r_j_k_per_w, 0.18564931, hd.r_j),
        (r.r_sf1_k_per_w, 0.062153396, hd.r_sf1),
        (r.r_sf2_k_per_w, 0.062074611, hd.r_sf2),
        (r.r_sa_conduction_k_per_w, 1.9580770, hd.r_sa_cond),
        (r.r_hr_conduction_k_per_w, 0.030369988, hd.r_hr_cond),
        (r.r_ha_conduction_k_per_w, 0.046667454, hd.r_ha_cond),
    ];
    for (got, lit, formula) in literal {
        assert!(rel(got, lit) < 1e-6, "got {got}, literal {lit}");
        assert!(rel(got, formula) < 1e-12, "got {got}, formula {formula}");
    }
    assert!(rel(r.rotor_end_area_m2, hd.a_end) < 1e-12);
    assert!(rel(r.housing_radial_area_m2, hd.a_r) < 1e-12);
    assert!(rel(r.housing_axial_area_m2, hd.a_a) < 1e-12);
}

#[test]
fn heat_capacities_match_the_bodies_by_hand() {
    let p = worked_geometry();
    let c = ThermalNetwork::new(&p).unwrap().heat_capacities_j_per_k();
    let rs = 0.0085;
    let rb: f64 = 3.969e-3 / 2.0;
    let ri = 0.013 - rb;
    let rm = 0.013;
    let re = 0.013 + rb;
    let ro = 0.0175;
    let rj = 0.05;
    let rhi = 0.05 + 0.127e-3;
    let w = 0.02;
    let ball_v = 32.0 * 4.0 / 3.0 * PI * rb.powi(3);
    let rc_race = 7800.0 * 475.0;
    let inner_ring = rc_race * PI * (ri * ri - rs * rs) * w;
    let outer_ring = rc_race * PI * (ro * ro - re * re) * w;
    let journal = 7850.0 * 475.0 * PI * (rj * rj - ro * ro) * 0.025;
    let grease = 0.3 * (PI * (re * re - ri * ri) * w - ball_v) * 900.0 * 1900.0;
    let balls = ball_v * 3200.0 * 700.0;
    let rotor = 7850.0 * 475.0 * PI * rs * rs * (0.02 + 0.01);
    let film = 870.0 * 1900.0 * PI * (rhi * rhi - rj * rj) * 0.025;
    let housing = 7850.0 * 486.0 * PI * (0.07f64.powi(2) - rhi * rhi) * 0.035;
    // Balls: 32 * 4/3 pi (1.9845e-3)^3 = 1.0477e-6 m^3 -> 3.353 g -> 2.347 J/K.
    assert!(rel(c[BALL], balls) < 1e-12 && rel(c[BALL], 2.3470) < 1e-3, "{}", c[BALL]);
    // Rotor stub pi 0.0085^2 * 0.03 m * 7850 * 475 = 25.39 J/K.
    assert!(rel(c[SHAFT], rotor) < 1e-12 && rel(c[SHAFT], 25.392) < 1e-3, "{}", c[SHAFT]);
    assert!(rel(c[FILM], film) < 1e-12);
    assert!(rel(c[HOUSING], housing) < 1e-12);
    // The inner ring is shared between its faces with weights (2a + b) : (a + 2b).
    let inner_bore_share = inner_ring * (2.0 * rs + ri) / (3.0 * (rs + ri));
    assert!(rel(c[INNER_RACE], inner_bore_share) < 1e-12);
    // Grease halves: pitch circle splits the free annulus.
    let grease_in = 0.3 * (PI * (rm * rm - ri * ri) * w - ball_v / 2.0) * 900.0 * 1900.0;
    assert!(rel(c[INNER_LUBRICANT], inner_ring - inner_bore_share + grease_in) < 1e-12);
    let total: f64 = c.iter().sum();
    let bodies = rotor + inner_ring + grease + balls + outer_ring + journal + film + housing;
    assert!(rel(total, bodies) < 1e-12, "{total} vs {bodies}");

    // The journal sits whole on T_j by default; the outer race OD node keeps only its ring share.
    let outer_od_share = outer_ring * (re + 2.0 * ro) / (3.0 * (re + ro));
    assert!(rel(c[OUTER_RACE], outer_od_share) < 1e-12, "{}", c[OUTER_RACE]);
    assert!(rel(c[JOURNAL], journal) < 1e-12, "{}", c[JOURNAL]);
    let mut pj = p.clone();
    pj.journal_lumping = JournalLumping::FaceShapeFunctions;
    let cj = ThermalNetwork::new(&pj).unwrap().heat_capacities_j_per_k();
    let journal_in = journal * (2.0 * ro + rj) / (3.0 * (ro + rj));
    assert!(rel(cj[OUTER_RACE], outer_od_share + journal_in) < 1e-12);
    assert!(rel(cj[JOURNAL], journal - journal_in) < 1e-12);
    assert!(rel(cj.iter().sum::<f64>(), bodies) < 1e-12);

    // Whole-body lumping moves mass between nodes but keeps every body's total.
    let mut pw = p.clone();
    pw.ring_lumping = RingLumping::WholeBody;
    let cw = ThermalNetwork::new(&pw).unwrap().heat_capacities_j_per_k();
    assert!(rel(cw[INNER_RACE], inner_ring) < 1e-12);
    assert!(rel(cw[INNER_LUBRICANT], grease_in) < 1e-12);
    assert!(rel(cw[OUTER_RACE], outer_ring) < 1e-12);
    assert!(rel(cw[JOURNAL], journal) < 1e-12);
    assert!(rel(cw.iter().sum::<f64>(), bodies) < 1e-12);
    pw.grease_fill_fraction = 0.0;
    assert!(matches!(
        ThermalNetwork::new(&pw),
        Err(ThermalError::InvalidParameter { field: "grease_fill_fraction", .. })
    ));
}

#[test]
fn linear_steady_state_matches_series_parallel_reduction() {
    // Fixed h = 23 W/m^2K; only the damper loss (20 W) at the film node; rotor in contact.
    // From T_sf heat leaves by two branches to ambient:
    //   A: R_sf2 + R_h                         (housing side)
    //   B: R_sf1 + R_j + R_e + (R_b||R_Le) + (R_b||R_Li) + R_i + R_sr + R_sa  (bearing/rotor side)
    // T_sf - T_inf = Q (A || B); each branch carries (T_sf - T_inf)/R_branch and each node on it
    // sits at T_inf + (heat) * (resistance still to go).
    let h = 23.0;
    let p = linear_params(h);
    let net = ThermalNetwork::new(&p).unwrap();
    let hd = hand(&p);
    let q = 20.0;
    let amb = 27.0;
    let r_h = 1.0 / (series_film(hd.r_hr_cond, h, hd.a_r) + series_film(hd.r_ha_cond, h, hd.a_a));
    let r_sa = hd.r_sa_cond + 1.0 / (h * hd.a_end);
    let par = |a: f64, b: f64| a * b / (a + b);
    let r_ball_out = par(hd.r_b, hd.r_le);
    let r_ball_in = par(hd.r_b, hd.r_li);
    let branch_a = hd.r_sf2 + r_h;
    let to_go_shaft = r_sa;
    let to_go_inner = to_go_shaft + hd.r_sr;
    let to_go_li = to_go_inner + hd.r_i;
    let to_go_ball = to_go_li + r_ball_in;
    let to_go_le = to_go_ball + r_ball_out;
    let to_go_e = to_go_le + hd.r_e;
    let to_go_j = to_go_e + hd.r_j;
    let branch_b = to_go_j + hd.r_sf1;
    let rise_film = q * par(branch_a, branch_b);
    let qa = rise_film / branch_a;
    let qb = rise_film / branch_b;
    let expected = [
        qb * to_go_shaft,
        qb * to_go_inner,
        qb * to_go_li,
        qb * to_go_ball,
        qb * to_go_le,
        qb * to_go_e,
        qb * to_go_j,
        rise_film,
        qa * r_h,
    ];
    let inputs = HeatInputs { damper_power_w: q, ..Default::default() };
    let t = net.steady_state(amb, &inputs, true).unwrap();
    for k in 0..NODES {
        assert!(rel(t[k] - amb, expected[k]) < 1e-9, "{}: {} vs {}", NODE_NAMES[k], t[k] - amb, expected[k]);
    }
    // Most of the damper heat goes out through the housing (short, conductive path).
    assert!(qa > 10.0 * qb);
}

#[test]
fn linear_steady_state_matches_dense_solve_contact_on_and_off() {
    let h = 15.0;
    let p = linear_params(h);
    let net = ThermalNetwork::new(&p).unwrap();
    let hd = hand(&p);
    let amb = 20.0;
    let inputs = HeatInputs { rub_power_w: 40.0, drag_power_w: 30.0, damper_power_w: 10.0 };
    for contact in [true, false] {
        let m = dense_system(&hd, h, contact);
        let mut rhs = DVector::<f64>::zeros(NODES);
        rhs[SHAFT] = 20.0; // H_r / 2 to the rotor (assumption b)
        rhs[INNER_RACE] = 20.0; // H_r / 2 to the race
                                // H_ie: the ball's Blok share f_b straight to the ball, the rest halved on the films.
        let f_b = p.drag_heat_ball_fraction;
        rhs[INNER_LUBRICANT] = 15.0 * (1.0 - f_b);
        rhs[BALL] = 30.0 * f_b;
        rhs[OUTER_LUBRICANT] = 15.0 * (1.0 - f_b);
        rhs[FILM] = 10.0; // H_sf
        let x = m.lu().solve(&rhs).unwrap();
        let t = net.steady_state(amb, &inputs, contact).unwrap();
        for k in 0..NODES {
            assert!(
                rel(t[k] - amb, x[k]) < 1e-9,
                "contact {contact} {}: {} vs {}",
                NODE_NAMES[k],
                t[k] - amb,
                x[k]
            );
        }
    }
}

#[test]
fn free_convection_steady_state_balances_and_is_stationary() {
    let p = ThermalParams::paper_default();
    let net = ThermalNetwork::new(&p).unwrap();
    let amb = 27.0;
    let inputs = HeatInputs { rub_power_w: 100.0, drag_power_w: 100.0, damper_power_w: 0.0 };
    let t = net.steady_state(amb, &inputs, true).unwrap();
    let mut d = [0.0; NODES];
    net.derivatives(&t, amb, &inputs, true, &mut d);
    let c = net.heat_capacities_j_per_k();
    for k in 0..NODES {
        // Net heat into each node vanishes (relative to the 200 W throughput).
        assert!((d[k] * c[k]).abs() < 1e-8 * 200.0, "{} residual {} W", NODE_NAMES[k], d[k] * c[k]);
    }
    // All 200 W leave by convection; check the housing + rotor-end loss by the law itself.
    let hd = hand(&p);
    let law = |dt: f64, r: f64, a: f64| series_film(r, 23.0 * dt.abs().powf(0.25), a) * dt;
    let dts = t[SHAFT] - amb;
    let dth = t[HOUSING] - amb;
    let out =
        law(dts, hd.r_sa_cond, hd.a_end) + law(dth, hd.r_hr_cond, hd.a_r) + law(dth, hd.r_ha_cond, hd.a_a);
    assert!(rel(out, 200.0) < 1e-9, "{out}");
    assert!(rel(net.convected_power_w(&t, amb), 200.0) < 1e-9);
    // Temperatures fall monotonically from the race bore outward, as heat flows outward.
    for k in INNER_RACE..HOUSING {
        assert!(t[k] > t[k + 1], "{} !> {}", NODE_NAMES[k], NODE_NAMES[k + 1]);
    }
    println!("steady rises for 100 W rub + 100 W drag, contact on:");
    for k in 0..NODES {
        println!("  {:5} {:8.2} K", NODE_NAMES[k], t[k] - amb);
    }
}

#[test]
fn energy_is_conserved_under_time_varying_input() {
    let p = ThermalParams::paper_default();
    let net = ThermalNetwork::new(&p).unwrap();
    let c = net.heat_capacities_j_per_k();
    let amb = 27.0;
    let mut t = [amb; NODES];
    let dt = 0.01;
    let steps = 300_000; // 3000 s, long enough for convection to carry a large share
    let mut generated = 0.0;
    let mut convected = 0.0;
    let inputs_at = |time: f64| {
        // A rub burst (drop) then intermittent light rubbing, a wavy drag loss, a damper loss.
        let rub = if time < 0.5 {
            4000.0
        } else if (time % 20.0) < 5.0 {
            60.0 * (1.0 + (0.3 * time).sin())
        } else {
            0.0
        };
        HeatInputs {
            rub_power_w: rub,
            drag_power_w: 40.0 + 30.0 * (0.05 * time).sin(),
            damper_power_w: 5.0 + 5.0 * (0.01 * time).cos(),
        }
    };
    for s in 0..steps {
        let time = s as f64 * dt;
        // Inputs are held over each step (piecewise constant), so their energy is exact.
        let inp = inputs_at(time);
        let contact = inp.rub_power_w > 0.0;
        generated += dt * (inp.rub_power_w + inp.drag_power_w + inp.damper_power_w);
        convected += rk4_step(&net, &mut t, amb, &inp, contact, dt);
    }
    let stored: f64 = (0..NODES).map(|k| c[k] * (t[k] - amb)).sum();
    assert!(convected > 0.2 * generated, "test should exercise convection: {convected} of {generated}");
    let err = (generated - stored - convected).abs() / generated;
    assert!(err < 1e-3, "generated {generated} J, stored {stored} J, convected {convected} J, err {err}");
    println!("generated {generated:.1} J stored {stored:.1} J convected {convected:.1} J err {err:.2e}");
}

#[test]
fn isolated_shaft_cools_with_its_time_constant() {
    // Out of contact the shaft node is linked only to ambient through R_sa, so with a fixed
    // film coefficient it is a single lumped node: tau = C_s R_sa.
    let h = 23.0;
    let p = linear_params(h);
    let net = ThermalNetwork::new(&p).unwrap();
    let rs: f64 = 0.0085;
    // C_s = 7850 * 475 * pi 0.0085^2 * (L_s + w/2 = 0.03) = 25.392 J/K
    let c_s = 7850.0 * 475.0 * PI * rs * rs * 0.03;
    // R_sa = 0.02/(45 pi 0.0085^2) + 1/(23 pi 0.0085^2) = 1.958 + 191.55 = 193.51 K/W
    let r_sa = 0.02 / (45.0 * PI * rs * rs) + 1.0 / (h * PI * rs * rs);
    let tau = c_s * r_sa; // ~4914 s
    assert!(rel(tau, 4913.7) < 1e-3, "{tau}");
    let amb = 20.0;
    let mut t = [amb; NODES];
    t[SHAFT] = 120.0;
    let dt = tau / 2000.0;
    let inp = HeatInputs::default();
    let mut time = 0.0;
    for checkpoint in [1.0, 2.0, 4.0] {
        while time < checkpoint * tau - 1e-9 * tau {
            rk4_step(&net, &mut t, amb, &inp, false, dt);
            time += dt;
        }
        let expected = 100.0 * (-time / tau).exp();
        assert!(rel(t[SHAFT] - amb, expected) < 1e-8, "t/tau {checkpoint}: {} vs {expected}", t[SHAFT] - amb);
        for k in INNER_RACE..NODES {
            assert_eq!(t[k], amb, "{} must not see the rotor out of contact", NODE_NAMES[k]);
        }
    }
}

#[test]
fn isolated_shaft_follows_the_free_convection_law() {
    // With h = 23 dT^0.25 and the shaft conduction made negligible (very conductive rotor),
    // C dθ/dt = -23 A θ^1.25, whose solution is θ^-0.25 = θ0^-0.25 + 0.25 (23 A / C) t.
    let mut p = ThermalParams::paper_default();
    p.rotor_conductivity_w_per_m_k = 1e12;
    let net = ThermalNetwork::new(&p).unwrap();
    let rs: f64 = 0.0085;
    let a = PI * rs * rs;
    let c_s = 7850.0 * 475.0 * a * 0.03;
    let k = 23.0 * a / c_s;
    let amb = 27.0;
    let mut t = [amb; NODES];
    t[SHAFT] = amb + 300.0;
    let dt = 5.0;
    let mut time = 0.0;
    for _ in 0..4000 {
        rk4_step(&net, &mut t, amb, &HeatInputs::default(), false, dt);
        time += dt;
    }
    let theta = (300.0f64.powf(-0.25) + 0.25 * k * time).powf(-4.0);
    assert!(rel(t[SHAFT] - amb, theta) < 1e-6, "{} vs {theta}", t[SHAFT] - amb);
    // and it is clearly not the linear law with h frozen at the start value
    let frozen = 300.0 * (-(k * 300.0f64.powf(0.25)) * time).exp();
    assert!(rel(theta, frozen) > 0.5);
}

#[test]
fn rotor_contact_switches_the_shaft_race_link() {
    let p = ThermalParams::paper_default();
    let net = ThermalNetwork::new(&p).unwrap();
    let c = net.heat_capacities_j_per_k();
    let hd = hand(&p);
    let amb = 27.0;
    let mut t = [amb; NODES];
    t[SHAFT] = 127.0;
    let mut d = [0.0; NODES];
    let none = HeatInputs::default();
    // Rotor convection at a 100-K rise: h = 23 * 100^0.25 = 72.73 W/m^2K.
    let g_sa = series_film(hd.r_sa_cond, 23.0 * 100f64.powf(0.25), hd.a_end);

    net.derivatives(&t, amb, &none, false, &mut d);
    assert_eq!(d[INNER_RACE], 0.0, "no heat shaft -> race out of contact");
    assert!(rel(-d[SHAFT] * c[SHAFT], g_sa * 100.0) < 1e-12);
    for (k, dk) in d.iter().enumerate().skip(INNER_RACE) {
        assert_eq!(*dk, 0.0, "node {k}");
    }

    net.derivatives(&t, amb, &none, true, &mut d);
    // q = 100 K / R_sr = 100 / 0.35368 = 282.7 W into the race.
    let q = 100.0 / hd.r_sr;
    assert!(rel(d[INNER_RACE] * c[INNER_RACE], q) < 1e-12, "{}", d[INNER_RACE] * c[INNER_RACE]);
    assert!(rel(-d[SHAFT] * c[SHAFT], q + g_sa * 100.0) < 1e-12);

    // Steady rub: in contact the rotor's half reaches the housing through the race; out of
    // contact it can only leave by the 57-mm^2 end face and the bearing sees only its half.
    let rub = HeatInputs { rub_power_w: 10.0, ..Default::default() };
    let on = net.steady_state(amb, &rub, true).unwrap();
    let off = net.steady_state(amb, &rub, false).unwrap();
    assert!(off[SHAFT] - amb > 5.0 * (on[SHAFT] - amb));
    assert!(off[HOUSING] < on[HOUSING]);
    // Out of contact the rotor balances its 5 W alone (free convection + stub conduction).
    let g = series_film(hd.r_sa_cond, 23.0 * (off[SHAFT] - amb).powf(0.25), hd.a_end);
    assert!(rel(g * (off[SHAFT] - amb), 5.0) < 1e-9);
}

#[test]
fn heat_sources_enter_the_documented_nodes() {
    let p = ThermalParams::paper_default();
    let net = ThermalNetwork::new(&p).unwrap();
    let c = net.heat_capacities_j_per_k();
    let amb = 27.0;
    let t = [amb; NODES];
    let mut d = [0.0; NODES];
    let inp = HeatInputs { rub_power_w: 100.0, drag_power_w: 60.0, damper_power_w: 7.0 };
    net.derivatives(&t, amb, &inp, true, &mut d);
    // Drag: 0.39 of 60 W (23.4 W) to the ball, the remaining 36.6 W halved on the two films.
    assert_eq!(p.drag_heat_ball_fraction, 0.39);
    let expected = [50.0, 50.0, 18.3, 23.4, 18.3, 0.0, 0.0, 7.0, 0.0];
    for k in 0..NODES {
        assert!((d[k] * c[k] - expected[k]).abs() < 1e-12, "{}: {}", NODE_NAMES[k], d[k] * c[k]);
    }
    // With no ball share the drag heat is on the film nodes only.
    let mut p0 = p.clone();
    p0.drag_heat_ball_fraction = 0.0;
    let net0 = ThermalNetwork::new(&p0).unwrap();
    let c0 = net0.heat_capacities_j_per_k();
    net0.derivatives(&t, amb, &inp, true, &mut d);
    let expected0 = [50.0, 50.0, 30.0, 0.0, 30.0, 0.0, 0.0, 7.0, 0.0];
    for k in 0..NODES {
        assert!((d[k] * c0[k] - expected0[k]).abs() < 1e-12, "{}: {}", NODE_NAMES[k], d[k] * c0[k]);
    }
    // Nothing convects at ambient, and h stays finite there.
    assert_eq!(net.convected_power_w(&t, amb), 0.0);
    assert_eq!(net.convection_h_w_per_m2_k(0.0), 0.0);
    // No heat in, nothing moves; the steady state is ambient even with the rotor isolated.
    let s = net.steady_state(amb, &HeatInputs::default(), false).unwrap();
    for (k, sk) in s.iter().enumerate() {
        assert!((sk - amb).abs() < 1e-9, "node {k}: {sk}");
    }
}

#[test]
fn thermal_expansion_and_induced_load_worked_example() {
    // Paper-default geometry: r_s = 8.5 mm, r_i = 11.0155 mm, r_e = 14.9845 mm, r_j = 50 mm,
    // r_b = 1.9845 mm; xi_race = 12.5e-6 /K, xi_ball = 3.2e-6 /K. Rises taken from the paper's
    // reference case (dT_i 55.6, dT_Li 37.9, dT_b 29.3, dT_Le 9.3) and dT_j = 2.0 K.
    let p = worked_geometry();
    // Inner ring, linear 55.6 (r_s) -> 37.9 (r_i):
    //   T_bar = [55.6 (2*8.5 + 11.0155) + 37.9 (2*11.0155 + 8.5)] / (3 (8.5 + 11.0155))
    //         = [1557.66 + 1157.12] / 58.5465 = 46.3698 K
    //   u(r_i) = 12.5e-6 * 0.0110155 * 46.3698 = 6.38483e-6 m
    //   u(r_s) = 12.5e-6 * 0.0085 * 46.3698 = 4.92679e-6 m (Eq. 19 as printed, without 1 + nu)
    let eps_i = inner_race_expansion_m(&p, 55.6, 37.9);
    assert!(rel(eps_i, 6.384825e-6) < 1e-6, "{eps_i}");
    assert!(rel(inner_race_bore_expansion_m(&p, 55.6, 37.9), 4.926786e-6) < 1e-6);
    // Outer race + journal, linear 9.3 (r_e) -> 2.0 (r_j):
    //   T_bar = [9.3 (2*14.9845 + 50) + 2.0 (2*50 + 14.9845)] / (3 (14.9845 + 50))
    //         = [743.712 + 229.969] / 194.9535 = 4.99443 K
    //   u(r_e) = 12.5e-6 * 0.0149845 * 4.99443 = 9.35487e-7 m
    let eps_e = outer_race_expansion_m(&p, 9.3, 2.0);
    assert!(rel(eps_e, 9.354871e-7) < 1e-6, "{eps_e}");
    // Ball: 3.2e-6 * 1.9845e-3 * 29.3 = 1.86067e-7 m
    let eps_b = ball_expansion_m(&p, 29.3);
    assert!(rel(eps_b, 1.8606672e-7) < 1e-6, "{eps_b}");
    // eps = 1.86067e-7 + 0.5 (6.38483e-6 - 9.35487e-7) cos 15deg
    //     = 1.86067e-7 + 0.5 * 5.44934e-6 * 0.965926 = 2.81789e-6 m
    let eps = relative_expansion_m(eps_b, eps_i, eps_e, 15f64.to_radians().cos());
    assert!(rel(eps, 2.817895e-6) < 1e-6, "{eps}");
    // F = 6e9 N/m^1.5 * (2.81789e-6)^1.5 = 6e9 * 4.73028e-9 = 28.382 N
    let f = thermally_induced_load_n(6.0e9, eps);
    assert!(rel(f, 28.3817) < 1e-5, "{f}");
    // Clearance (eps <= 0) carries no load.
    assert_eq!(thermally_induced_load_n(6.0e9, -1e-6), 0.0);
    assert_eq!(thermally_induced_load_n(6.0e9, 0.0), 0.0);
    assert_eq!(thermally_induced_load_n(6.0e9, relative_expansion_m(0.0, 1e-6, 3e-6, 0.2f64.cos())), 0.0);

    // The printed (1 + nu) form: every ring growth x 1.3.
    let mut q = p.clone();
    q.ring_expansion_model = RingExpansionModel::AxiallyRestrained;
    assert!(rel(inner_race_expansion_m(&q, 55.6, 37.9), 1.3 * 6.384825e-6) < 1e-6);
    assert!(rel(outer_race_expansion_m(&q, 9.3, 2.0), 1.3 * 9.354871e-7) < 1e-6);
    assert_eq!(ball_expansion_m(&q, 29.3), eps_b);
    // eps = 1.86067e-7 + 0.5 * 1.3 * 5.44934e-6 * 0.965926 = 3.60744e-6 -> F = 41.110 N
    let eps_r = relative_expansion_m(
        eps_b,
        inner_race_expansion_m(&q, 55.6, 37.9),
        outer_race_expansion_m(&q, 9.3, 2.0),
        15f64.to_radians().cos(),
    );
    assert!(rel(thermally_induced_load_n(6.0e9, eps_r), 41.1103) < 1e-5);
}

/// Finite-difference solution of the axisymmetric thermoelastic ring a..b with free faces and
/// a linear temperature rise; `plane_strain` holds eps_z = 0, otherwise plane stress.
/// Returns u(a), u(b).
fn fd_ring(a: f64, b: f64, ta: f64, tb: f64, alpha: f64, nu: f64, plane_strain: bool) -> (f64, f64) {
    let n = 801;
    let hstep = (b - a) / (n - 1) as f64;
    let r = |i: usize| a + i as f64 * hstep;
    let dtdr = (tb - ta) / (b - a);
    let temp = |rr: f64| ta + dtdr * (rr - a);
    // u'' + u'/r - u/r^2 = K alpha T',  sigma_r = 0: u' + m u/r = (1+nu) alpha T / s
    let (kk, m_coef, s) =
        if plane_strain { ((1.0 + nu) / (1.0 - nu), nu / (1.0 - nu), 1.0 - nu) } else { (1.0 + nu, nu, 1.0) };
    let mut mat = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    for i in 1..n - 1 {
        let ri = r(i);
        mat[(i, i - 1)] = 1.0 / (hstep * hstep) - 1.0 / (2.0 * hstep * ri);
        mat[(i, i)] = -2.0 / (hstep * hstep) - 1.0 / (ri * ri);
        mat[(i, i + 1)] = 1.0 / (hstep * hstep) + 1.0 / (2.0 * hstep * ri);
        rhs[i] = kk * alpha * dtdr;
    }
    // one-sided second-order derivatives at the faces
    mat[(0, 0)] = -3.0 / (2.0 * hstep) + m_coef / a;
    mat[(0, 1)] = 4.0 / (2.0 * hstep);
    mat[(0, 2)] = -1.0 / (2.0 * hstep);
    rhs[0] = (1.0 + nu) * alpha * temp(a) / s;
    mat[(n - 1, n - 1)] = 3.0 / (2.0 * hstep) + m_coef / b;
    mat[(n - 1, n - 2)] = -4.0 / (2.0 * hstep);
    mat[(n - 1, n - 3)] = 1.0 / (2.0 * hstep);
    rhs[n - 1] = (1.0 + nu) * alpha * temp(b) / s;
    let u = mat.lu().solve(&rhs).unwrap();
    (u[0], u[n - 1])
}

#[test]
fn ring_growth_formulas_agree_with_thick_ring_elasticity() {
    // Eqs. 18-19 checked against the thermoelastic ring solved numerically: free faces give
    // u = xi r T_bar (our default); the printed (1 + nu) factor is the plane-strain, eps_z = 0
    // solution.
    let p = worked_geometry();
    let mut q = p.clone();
    q.ring_expansion_model = RingExpansionModel::AxiallyRestrained;
    let (rs, ri, re, rj) = (0.0085, 0.013 - 3.969e-3 / 2.0, 0.013 + 3.969e-3 / 2.0, 0.05);
    let (alpha, nu) = (12.5e-6, 0.3);

    let (u_bore, u_raceway) = fd_ring(rs, ri, 55.6, 37.9, alpha, nu, false);
    assert!(
        rel(inner_race_expansion_m(&p, 55.6, 37.9), u_raceway) < 1e-4,
        "{} {}",
        inner_race_expansion_m(&p, 55.6, 37.9),
        u_raceway
    );
    assert!(rel(inner_race_bore_expansion_m(&p, 55.6, 37.9), u_bore) < 1e-4);
    let (u_out_race, _) = fd_ring(re, rj, 9.3, 2.0, alpha, nu, false);
    assert!(rel(outer_race_expansion_m(&p, 9.3, 2.0), u_out_race) < 1e-4);

    let (_, u_raceway_ps) = fd_ring(rs, ri, 55.6, 37.9, alpha, nu, true);
    assert!(rel(inner_race_expansion_m(&q, 55.6, 37.9), u_raceway_ps) < 1e-4);
    let (u_out_ps, _) = fd_ring(re, rj, 9.3, 2.0, alpha, nu, true);
    assert!(rel(outer_race_expansion_m(&q, 9.3, 2.0), u_out_ps) < 1e-4);
    // and the two differ by the claimed 1 + nu
    assert!(rel(u_raceway_ps / u_raceway, 1.3) < 1e-4);
}

#[test]
fn viscosity_update() {
    // 30.5 cP (Table 4) after a 10-K rise with beta = 0.03: 0.0305 * e^-0.3 = 0.0225950 Pa s
    let mu = oil_viscosity_pa_s(0.0305, ISO_VG32_VISCOSITY_BETA_PER_C, 10.0);
    assert!(rel(mu, 0.02259495573) < 1e-9, "{mu}");
    assert_eq!(oil_viscosity_pa_s(0.0305, 0.03, 0.0), 0.0305);
    assert_eq!(ThermalParams::paper_default().damper_oil_viscosity_beta_per_c, 0.03);
}

#[test]
fn validation_names_the_field_and_serde_rejects_unknown_fields() {
    let mut p = ThermalParams::paper_default();
    p.lubricant_conductivity_w_per_m_k = 0.0;
    match ThermalNetwork::new(&p) {
        Err(ThermalError::InvalidParameter { field, .. }) => {
            assert_eq!(field, "lubricant_conductivity_w_per_m_k")
        }
        other => panic!("{other:?}"),
    }
    let mut p = ThermalParams::paper_default();
    p.pitch_diameter_m = 0.020; // groove bottom 8.0 mm < bore radius 8.5 mm
    match p.validate() {
        Err(ThermalError::InvalidParameter { field, .. }) => assert_eq!(field, "pitch_diameter_m"),
        other => panic!("{other:?}"),
    }
    let mut p = ThermalParams::paper_default();
    p.convection_exponent = 0.8;
    assert!(matches!(p.validate(), Err(ThermalError::InvalidParameter { field: "convection_exponent", .. })));
    let mut p = ThermalParams::paper_default();
    p.drag_heat_inner_fraction = 1.5;
    assert!(matches!(
        p.validate(),
        Err(ThermalError::InvalidParameter { field: "drag_heat_inner_fraction", .. })
    ));
    assert!(ThermalParams::paper_default().validate().is_ok());

    use serde::de::value::{Error as DeError, MapDeserializer};
    use serde::Deserialize;
    let map = MapDeserializer::<_, DeError>::new(vec![("bogus_field_m", 1.0f64)].into_iter());
    let err = ThermalParams::deserialize(map).unwrap_err().to_string();
    assert!(err.contains("unknown field"), "{err}");
}
