//! Tests of the finite-element squeeze-film damper against closed forms, symmetry, energy
//! balance, mesh convergence and the cached (economised) path. Run with `-- --nocapture` to see
//! the measured errors.

use flywheel_hil::model::sfd_fe::*;
use serde::Deserialize;
use std::f64::consts::PI;

const MU: f64 = 0.0305; // 30.5 cP, paper case I-3

fn short_geom(l_over_d: f64, supply_pa: f64) -> SfdGeometry {
    SfdGeometry {
        radius_m: 0.05,
        length_m: l_over_d * 0.1,
        clearance_m: 0.127e-3,
        supply_pressure_pa: supply_pa,
    }
}

fn rel(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1) / b.0.hypot(b.1)
}

/// Circular whirl state at eccentricity ratio `eps`, angle `psi`, whirl rate `w` (rad/s).
fn whirl(c: f64, eps: f64, psi: f64, w: f64) -> (f64, f64, f64, f64) {
    let e = eps * c;
    (e * psi.cos(), e * psi.sin(), -e * w * psi.sin(), e * w * psi.cos())
}

/// Brute-force Ocvirk film force from Eq. 10 directly (fixed frame, midpoint rule).
fn ocvirk_brute(g: &SfdGeometry, s: (f64, f64, f64, f64), mu: f64, pi_film: bool) -> (f64, f64) {
    let (x, y, vx, vy) = s;
    let n = 200_000;
    let (mut fx, mut fy) = (0.0, 0.0);
    for k in 0..n {
        let th = 2.0 * PI * (k as f64 + 0.5) / n as f64;
        let h = g.clearance_m - x * th.cos() - y * th.sin();
        let hd = -vx * th.cos() - vy * th.sin();
        if pi_film && hd >= 0.0 {
            continue;
        }
        // ∫ p dz = −μ L³ ḣ / h³; F = −∫ p n R dθ dz
        let q = mu * g.length_m.powi(3) * hd / h.powi(3);
        fx += q * th.cos() * g.radius_m * 2.0 * PI / n as f64;
        fy += q * th.sin() * g.radius_m * 2.0 * PI / n as f64;
    }
    (fx, fy)
}

#[test]
fn short_bearing_reference_matches_quoted_closed_forms_and_quadrature() {
    let g = short_geom(0.1, 0.0);
    let (r, l, c) = (g.radius_m, g.length_m, g.clearance_m);
    let w = 700.0;
    for &eps in &[0.0, 0.3, 0.7, 0.9] {
        for &psi in &[0.0, 1.0, -2.5] {
            let s = whirl(c, eps, psi, w);
            let (fx, fy) = short_bearing_pi_film(&g, s.0, s.1, s.2, s.3, MU);
            let (fr, ft) = (fx * psi.cos() + fy * psi.sin(), -fx * psi.sin() + fy * psi.cos());
            let k = MU * r * l.powi(3) / (c * c) * eps * w;
            let ft_q = -k * PI / (2.0 * (1.0 - eps * eps).powf(1.5));
            let fr_q = -k * 2.0 * eps / (1.0 - eps * eps).powi(2);
            let scale = ft_q.abs().max(1e-300);
            assert!((ft - ft_q).abs() <= 1e-12 * scale + 1e-300, "eps {eps}: Ft {ft} vs {ft_q}");
            assert!((fr - fr_q).abs() <= 1e-12 * scale + 1e-300, "eps {eps}: Fr {fr} vs {fr_q}");
        }
    }
    // General motion (radial and tangential velocity), both film extents, against quadrature of
    // the definition.
    for s in [(0.2 * c, -0.4 * c, 0.05, 0.03), (-0.6 * c, 0.1 * c, -0.01, 0.08), (0.0, 0.0, 0.02, -0.01)] {
        let pi = short_bearing_pi_film(&g, s.0, s.1, s.2, s.3, MU);
        let full = short_bearing_full_film(&g, s.0, s.1, s.2, s.3, MU);
        assert!(rel(pi, ocvirk_brute(&g, s, MU, true)) < 1e-6, "pi {s:?}");
        assert!(rel(full, ocvirk_brute(&g, s, MU, false)) < 1e-6, "full {s:?}");
    }
    // 2π film, small centred whirl: C = π μ R L³ / c³.
    let s = whirl(c, 1e-6, 0.3, w);
    let (fx, fy) = short_bearing_full_film(&g, s.0, s.1, s.2, s.3, MU);
    let c_expect = PI * MU * r * l.powi(3) / c.powi(3);
    assert!((fx.hypot(fy) / (1e-6 * c * w) - c_expect).abs() < 1e-9 * c_expect);
}

#[test]
fn fe_converges_to_short_bearing_pi_film_for_short_damper() {
    // Supply = cavitation = 0 Pa, so the short-bearing π-film is the L/D → 0 limit.
    let meshes = [(16, 2), (32, 4), (64, 8), (128, 16), (256, 32)];
    let mut finest_err_01 = Vec::new();
    for l_over_d in [0.1, 0.05] {
        let g = short_geom(l_over_d, 0.0);
        let c = g.clearance_m;
        let states = [
            ("whirl eps0.3", whirl(c, 0.3, 0.0, 500.0)),
            ("whirl eps0.6", whirl(c, 0.6, 1.0, 500.0)),
            ("squeeze+whirl", (0.2 * c, -0.4 * c, 0.05, 0.03)),
        ];
        for (name, s) in states {
            let reference = short_bearing_pi_film(&g, s.0, s.1, s.2, s.3, MU);
            let meshes_here: &[(usize, usize)] = if l_over_d == 0.1 { &meshes } else { &meshes[4..] };
            let mut errs = Vec::new();
            for &(n, m) in meshes_here {
                let mut sfd = FeSfd::new(g, Mesh { n_circ: n, n_axial: m }, 0.05).unwrap();
                let f = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
                errs.push(rel((f.fx_n, f.fy_n), reference));
            }
            println!(
                "L/D {l_over_d} {name}: |F_sb| = {:.4} N, FE rel. errors {:?}",
                reference.0.hypot(reference.1),
                errs.iter().map(|e| format!("{e:.2e}")).collect::<Vec<_>>()
            );
            if l_over_d == 0.1 {
                for k in 1..errs.len() {
                    assert!(errs[k] < errs[k - 1], "{name}: error must decrease with refinement: {errs:?}");
                }
                assert!(*errs.last().unwrap() < 0.02, "{name}: finest error {errs:?}");
                finest_err_01.push(*errs.last().unwrap());
            } else {
                // The remaining gap is the finite-length effect, O((L/D)²): halving L/D must cut it
                // by well over half.
                let k = ["whirl eps0.3", "whirl eps0.6", "squeeze+whirl"]
                    .iter()
                    .position(|x| *x == name)
                    .unwrap();
                let e01 = finest_err_01[k];
                println!("   finite-length gap ratio (L/D 0.05 vs 0.1): {:.3}", errs[0] / e01);
                assert!(errs[0] < 0.45 * e01, "{name}: {} vs {e01}", errs[0]);
            }
        }
    }
}

#[test]
fn no_cavitation_centred_whirl_gives_two_pi_film_damping() {
    let w = 100.0;
    for (l_over_d, mesh, tol) in
        [(0.1, Mesh { n_circ: 128, n_axial: 16 }, 0.015), (0.25, Mesh { n_circ: 64, n_axial: 20 }, f64::NAN)]
    {
        let g = short_geom(l_over_d, 0.2e6);
        let (r, l, c) = (g.radius_m, g.length_m, g.clearance_m);
        let mut sfd = FeSfd::new(g, mesh, 0.05).unwrap();
        let s = whirl(c, 0.01, 0.7, w);
        let f = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
        assert_eq!(f.cavitated_fraction, 0.0, "supply must suppress cavitation");
        let c_fe = -f.tangential_n / (0.01 * c * w);
        let c_sb = PI * MU * r * l.powi(3) / c.powi(3);
        println!("L/D {l_over_d}: 2pi-film damping FE {c_fe:.2} N s/m, short bearing {c_sb:.2}, ratio {:.4}, Fr/Ft {:.1e}", c_fe / c_sb, f.radial_n / f.tangential_n);
        assert!(f.tangential_n < 0.0);
        assert!(f.radial_n.abs() < 1e-9 * f.tangential_n.abs(), "purely tangential: {f:?}");
        if tol.is_finite() {
            assert!((c_fe / c_sb - 1.0).abs() < tol);
        } else {
            // Finite length lets oil escape circumferentially: less damping than Ocvirk, not much.
            assert!(c_fe < c_sb && c_fe > 0.8 * c_sb);
        }
        // Linear film: doubling the whirl rate doubles the force.
        let s2 = whirl(c, 0.01, 0.7, 2.0 * w);
        let f2 = sfd.force_fresh(s2.0, s2.1, s2.2, s2.3, MU);
        assert!((f2.tangential_n - 2.0 * f.tangential_n).abs() < 1e-9 * f.tangential_n.abs());
    }
    // Off-centre general motion without cavitation follows the 2π short-bearing film too.
    let g = short_geom(0.1, 50e6);
    let c = g.clearance_m;
    let mut sfd = FeSfd::new(g, Mesh { n_circ: 128, n_axial: 16 }, 0.05).unwrap();
    let s = (0.35 * c, 0.3 * c, 0.04, -0.06);
    let f = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
    assert_eq!(f.cavitated_fraction, 0.0);
    let e = rel((f.fx_n, f.fy_n), short_bearing_full_film(&g, s.0, s.1, s.2, s.3, MU));
    println!("off-centre 2pi film: FE vs short bearing rel. error {e:.2e}");
    assert!(e < 0.02);
}

#[test]
fn zero_squeeze_velocity_gives_supply_pressure_and_no_force() {
    let g = SfdGeometry::paper_table2();
    let c = g.clearance_m;
    let mut sfd = FeSfd::new(g, Mesh::default(), 0.05).unwrap();
    let (x, y) = (0.5 * c * 2.0f64.cos(), 0.5 * c * 2.0f64.sin());
    // First a strongly cavitating call, so the warm-started set has to be released.
    let s = whirl(c, 0.5, 2.0, 4189.0);
    let f0 = sfd.force(s.0, s.1, s.2, s.3, MU);
    assert!(f0.cavitated_fraction > 0.2);
    let f = sfd.force(x, y, 0.0, 0.0, MU);
    let ff = sfd.force_fresh(x, y, 0.0, 0.0, MU);
    for f in [f, ff] {
        assert_eq!(f.cavitated_fraction, 0.0);
        assert!(f.fx_n.abs() < 1e-9 && f.fy_n.abs() < 1e-9, "{f:?}");
        assert!(f.power_loss_w.abs() < 1e-12);
    }
    sfd.force(x, y, 0.0, 0.0, MU);
    for &p in sfd.nodal_pressures_pa() {
        assert!((p - g.supply_pressure_pa).abs() < 1e-9 * g.supply_pressure_pa, "{p}");
    }
    // Ambient supply: all zero.
    let g0 = SfdGeometry { supply_pressure_pa: 0.0, ..g };
    let mut sfd0 = FeSfd::new(g0, Mesh::default(), 0.05).unwrap();
    let f = sfd0.force(x, y, 0.0, 0.0, MU);
    assert_eq!((f.fx_n, f.fy_n, f.power_loss_w), (0.0, 0.0, 0.0));
    assert!(sfd0.nodal_pressures_pa().iter().all(|&p| p == 0.0));
}

#[test]
fn symmetric_orbits_give_symmetric_pressures_and_forces() {
    let g = SfdGeometry::paper_table2();
    let c = g.clearance_m;
    let mesh = Mesh { n_circ: 32, n_axial: 10 };
    let (n, m1) = (mesh.n_circ, mesh.n_axial + 1);
    let mut sfd = FeSfd::new(g, mesh, 0.05).unwrap();

    // (a) Pure radial squeeze along +x: symmetric about the x axis, with cavitation behind.
    let f = sfd.force(0.4 * c, 0.0, 0.08, 0.0, MU);
    assert!(f.cavitated_fraction > 0.05 && f.cavitated_fraction < 0.95, "{f:?}");
    let p = sfd.nodal_pressures_pa().to_vec();
    let pmax = p.iter().cloned().fold(0.0, f64::max);
    for i in 0..n {
        for j in 0..m1 {
            let (a, b) = (p[i * m1 + j], p[((n - i) % n) * m1 + j]);
            assert!((a - b).abs() < 1e-9 * pmax, "station {i} axial {j}: {a} vs {b}");
        }
    }
    assert!(f.fy_n.abs() < 1e-9 * f.fx_n.abs() && f.tangential_n.abs() < 1e-9 * f.fx_n.abs());
    assert!(f.fx_n < 0.0, "squeeze force pushes the journal back");
    // Station 0 is the max-film line, opposite the journal.
    assert!((sfd.station_angle_rad(0) - PI).cos() > 1.0 - 1e-12);
    assert!((sfd.station_angle_rad(n / 2)).cos() > 1.0 - 1e-12, "min film at the journal side");

    // (b) Mirror image about the x axis (forward ↔ backward whirl): fx same, fy flips.
    let s = (0.3 * c, 0.45 * c, 0.03, -0.07);
    let a = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
    let b = sfd.force_fresh(s.0, -s.1, s.2, -s.3, MU);
    let tol = 1e-9 * a.fx_n.hypot(a.fy_n);
    assert!(a.cavitated_fraction > 0.05);
    assert!((a.fx_n - b.fx_n).abs() < tol && (a.fy_n + b.fy_n).abs() < tol, "{a:?} {b:?}");
    assert!((a.radial_n - b.radial_n).abs() < tol && (a.tangential_n + b.tangential_n).abs() < tol);
    assert!((a.power_loss_w - b.power_loss_w).abs() < 1e-9 * a.power_loss_w);
    assert!((a.cavitated_fraction - b.cavitated_fraction).abs() < 1e-12);

    // (c) Rotating the whole state rotates the force (the mesh follows the attitude).
    for alpha in [0.3, 2.0, -1.3] {
        let (ca, sa) = (f64::cos(alpha), f64::sin(alpha));
        let rot = |x: f64, y: f64| (ca * x - sa * y, sa * x + ca * y);
        let (x, y) = rot(s.0, s.1);
        let (vx, vy) = rot(s.2, s.3);
        let r = sfd.force_fresh(x, y, vx, vy, MU);
        let (ex, ey) = rot(a.fx_n, a.fy_n);
        assert!((r.fx_n - ex).abs() < tol && (r.fy_n - ey).abs() < tol, "alpha {alpha}");
        assert!((r.radial_n - a.radial_n).abs() < tol && (r.tangential_n - a.tangential_n).abs() < tol);
    }

    // (d) Without cavitation, reversing the velocity reverses P − P_a node by node.
    let gh = SfdGeometry { supply_pressure_pa: 20e6, ..g };
    let mut sh = FeSfd::new(gh, mesh, 0.05).unwrap();
    sh.force_fresh(s.0, s.1, s.2, s.3, MU);
    let p1 = sh.nodal_pressures_pa().to_vec();
    sh.force_fresh(s.0, s.1, -s.2, -s.3, MU);
    let p2 = sh.nodal_pressures_pa().to_vec();
    let amp = p1.iter().map(|p| (p - gh.supply_pressure_pa).abs()).fold(0.0, f64::max);
    assert!(amp > 1e5 && amp < gh.supply_pressure_pa);
    for (a, b) in p1.iter().zip(&p2) {
        assert!(((a - gh.supply_pressure_pa) + (b - gh.supply_pressure_pa)).abs() < 1e-9 * amp);
    }
}

#[test]
fn paper_geometry_mesh_convergence() {
    let g = SfdGeometry::paper_table2();
    let c = g.clearance_m;
    let states = [
        ("sync whirl eps0.4 @4189 rad/s", whirl(c, 0.4, 0.0, 4189.0)),
        ("drop-like eps0.6 squeeze+whirl", (0.6 * c * 0.6, -0.6 * c * 0.8, 0.06, 0.12)),
        ("slow whirl eps0.3 @300 rad/s", whirl(c, 0.3, 1.0, 300.0)),
    ];
    for (name, s) in states {
        let mut forces = Vec::new();
        for (n, m) in [(32, 10), (64, 20), (128, 40)] {
            let mut sfd = FeSfd::new(g, Mesh { n_circ: n, n_axial: m }, 0.05).unwrap();
            let f = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
            println!(
                "{name} {n}x{m}: Fr {:9.2} N  Ft {:9.2} N  P {:8.2} W  cav {:.3}",
                f.radial_n, f.tangential_n, f.power_loss_w, f.cavitated_fraction
            );
            forces.push(f);
        }
        let d = |a: &SfdForce, b: &SfdForce| (a.fx_n - b.fx_n).hypot(a.fy_n - b.fy_n) / b.fx_n.hypot(b.fy_n);
        let (d1, d2) = (d(&forces[0], &forces[1]), d(&forces[1], &forces[2]));
        println!("   |F32-F64|/|F64| = {d1:.2e}, |F64-F128|/|F128| = {d2:.2e}, ratio {:.2}", d2 / d1);
        assert!(d2 < 0.5 * d1, "{name}: differences must shrink ({d1}, {d2})");
        assert!(d2 < 0.01, "{name}: 64x20 within 1 % of 128x40");
        assert!(d1 < 0.05, "{name}: paper mesh within 5 % of 64x20");
        let pd = (forces[1].power_loss_w - forces[2].power_loss_w).abs() / forces[2].power_loss_w;
        assert!(pd < 0.01);
    }
}

/// Breathing whirl, rotor-drop like: synchronous whirl at 40 000 rev/min, eccentricity 0.1–0.7.
fn breathing_orbit(t: f64, c: f64) -> (f64, f64, f64, f64) {
    let (w, big_w) = (4189.0, 300.0);
    let e = c * (0.4 + 0.3 * (big_w * t).sin());
    let de = c * 0.3 * big_w * (big_w * t).cos();
    let (s, co) = (w * t).sin_cos();
    (e * co, e * s, de * co - e * w * s, de * s + e * w * co)
}

/// Max relative force error of `force` against `force_fresh` along a path, and the counters.
fn cached_error(
    opts: FeSfdOptions,
    path: &dyn Fn(usize) -> (f64, f64, f64, f64),
    n: usize,
) -> (f64, f64, SfdCounters) {
    let mut sfd = FeSfd::with_options(SfdGeometry::paper_table2(), opts).unwrap();
    let (mut e_f, mut e_p) = (0.0f64, 0.0f64);
    for k in 0..n {
        let (x, y, vx, vy) = path(k);
        let a = sfd.force(x, y, vx, vy, MU);
        let b = sfd.force_fresh(x, y, vx, vy, MU);
        e_f = e_f.max(rel((a.fx_n, a.fy_n), (b.fx_n, b.fy_n)));
        e_p = e_p.max((a.power_loss_w - b.power_loss_w).abs() / b.power_loss_w);
    }
    (e_f, e_p, sfd.counters())
}

#[test]
fn cached_force_matches_fresh_along_moving_orbits() {
    let c = SfdGeometry::paper_table2().clearance_m;
    let n = 4000;
    let orbit = |k: usize| breathing_orbit(k as f64 * 2.5e-6, c);
    let opts = |f: f64, crit: RefactorCriterion| FeSfdOptions {
        refactor_fraction: f,
        refactor_criterion: crit,
        ..FeSfdOptions::default()
    };

    // Refactor on every move: the economised path must reproduce the reference to round-off
    // (warm-started cavitated set, partial refactorisations and the O(N) Eq. 12 identity).
    let (e0, p0, c0) = cached_error(opts(0.0, RefactorCriterion::JournalDisplacement), &orbit, n);
    println!("fraction 0: max force err {e0:.1e}, power err {p0:.1e}, {c0:?}");
    assert!(e0 < 1e-9 && p0 < 1e-9);
    assert_eq!(c0.unconverged_calls, 0);

    // The paper's 5 % rule, and 1 %.
    let (e5, p5, c5) = cached_error(opts(0.05, RefactorCriterion::JournalDisplacement), &orbit, n);
    let (e1, _, c1) = cached_error(opts(0.01, RefactorCriterion::JournalDisplacement), &orbit, n);
    println!("whirl orbit, paper rule 5 %: max force err {e5:.2e}, power err {p5:.2e}, updates {} / {n}, solves/call {:.3}", c5.matrix_updates, c5.solves as f64 / n as f64);
    println!("whirl orbit, paper rule 1 %: max force err {e1:.2e}, updates {} / {n}", c1.matrix_updates);
    assert!(e5 < 0.01 && p5 < 0.01, "5 % rule on a whirl orbit stays within 1 %");
    assert!(e1 < 0.3 * e5, "error scales with the refactor fraction");
    assert!(c5.matrix_updates < n as u64 / 5, "economy: few updates");
    assert!((c5.solves as f64) < 1.1 * n as f64, "warm start: about one solve per call");
    assert_eq!(c5.unconverged_calls, 0);

    // Drop-like radial approach eps 0.05 → 0.85 (just below the 0.9 switch-off): the stale matrix
    // error is governed by |Δe| at the minimum film, which the paper's rule does not bound well.
    let radial = |k: usize| {
        let eps = 0.05 + 0.8 * k as f64 / n as f64;
        let (u, v) = (std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2);
        (eps * c * u, eps * c * v, 0.05 * u - 0.01 * v, 0.05 * v + 0.01 * u)
    };
    let (er5, _, cr5) = cached_error(opts(0.05, RefactorCriterion::JournalDisplacement), &radial, n);
    let (erm, _, crm) = cached_error(opts(0.01, RefactorCriterion::MinFilmRelative), &radial, n);
    let (erm_orbit, _, crm_orbit) = cached_error(opts(0.01, RefactorCriterion::MinFilmRelative), &orbit, n);
    println!(
        "radial approach, paper rule 5 %: max force err {er5:.2e}, updates {} / {n}",
        cr5.matrix_updates
    );
    println!(
        "radial approach, min-film rule 1 %: max force err {erm:.2e}, updates {} / {n}",
        crm.matrix_updates
    );
    println!(
        "whirl orbit, min-film rule 1 %: max force err {erm_orbit:.2e}, updates {} / {n}",
        crm_orbit.matrix_updates
    );
    assert!(erm < 0.03 && erm_orbit < 0.03, "min-film rule bounds the stale-matrix error");
    assert!(erm < er5);
}

#[test]
fn power_loss_balances_journal_work() {
    let c = 0.127e-3;
    // Supply at cavitation pressure: the film's dissipation is exactly the work the journal does
    // (−F·v), cavitation or not.
    for (g, s) in [
        (
            SfdGeometry { supply_pressure_pa: 0.0, ..SfdGeometry::paper_table2() },
            (0.5 * c, 0.2 * c, 0.05, 0.09),
        ),
        (
            SfdGeometry { supply_pressure_pa: 50e6, ..SfdGeometry::paper_table2() },
            (0.5 * c, 0.2 * c, 0.05, 0.09),
        ),
    ] {
        let mut sfd = FeSfd::new(g, Mesh::default(), 0.05).unwrap();
        for f in [sfd.force(s.0, s.1, s.2, s.3, MU), sfd.force_fresh(s.0, s.1, s.2, s.3, MU)] {
            let work = -(f.fx_n * s.2 + f.fy_n * s.3);
            assert!((f.power_loss_w - work).abs() < 1e-9 * work, "{f:?} vs {work}");
        }
    }
    // Supply above cavitation with a cavitated zone: −F·v − P = 2 P_a Σ_cav rᵢ (c³/μ) ≥ 0, the
    // work spent opening the cavity against the supply pressure; its sign is the reaction
    // condition r ≥ 0 of the complementarity rule.
    let g = SfdGeometry::paper_table2();
    let mut sfd = FeSfd::new(g, Mesh::default(), 0.05).unwrap();
    let s = whirl(c, 0.4, 0.0, 4189.0);
    let f = sfd.force(s.0, s.1, s.2, s.3, MU);
    let work = -(f.fx_n * s.2 + f.fy_n * s.3);
    println!(
        "paper case whirl: P = {:.2} W, -F.v = {work:.2} W, cav {:.3}",
        f.power_loss_w, f.cavitated_fraction
    );
    assert!(f.cavitated_fraction > 0.1 && f.power_loss_w < work && f.power_loss_w > 0.0);
}

#[test]
fn cavitation_rules_history_independence_and_positivity() {
    let g = SfdGeometry::paper_table2();
    let c = g.clearance_m;
    let a = (0.3 * c, 0.45 * c, 0.03, -0.07);
    let b = whirl(c, 0.7, -2.0, -4189.0);
    let mut sfd = FeSfd::new(g, Mesh::default(), 0.0).unwrap();
    let cold = sfd.force_fresh(a.0, a.1, a.2, a.3, MU);
    sfd.force(b.0, b.1, b.2, b.3, MU);
    let warm = sfd.force(a.0, a.1, a.2, a.3, MU);
    assert!(
        rel((warm.fx_n, warm.fy_n), (cold.fx_n, cold.fy_n)) < 1e-9,
        "warm start must not change the answer"
    );
    assert!(sfd.nodal_pressures_pa().iter().all(|&p| p >= -1e-6 * g.supply_pressure_pa));

    // The paper's clip-only back-substitution: also non-negative, never cavitates less, and
    // close to the complementarity answer.
    let mut clip = FeSfd::with_options(
        g,
        FeSfdOptions {
            cavitation_rule: CavitationRule::ClipNegative,
            refactor_fraction: 0.0,
            ..FeSfdOptions::default()
        },
    )
    .unwrap();
    for s in [a, b, whirl(c, 0.4, 0.0, 4189.0)] {
        let fc = clip.force(s.0, s.1, s.2, s.3, MU);
        assert!(clip.nodal_pressures_pa().iter().all(|&p| p >= -1e-6 * g.supply_pressure_pa));
        let fr = sfd.force_fresh(s.0, s.1, s.2, s.3, MU);
        let d = rel((fc.fx_n, fc.fy_n), (fr.fx_n, fr.fy_n));
        println!(
            "clip vs complementarity: cav {:.3} vs {:.3}, force diff {d:.2e}",
            fc.cavitated_fraction, fr.cavitated_fraction
        );
        assert!(fc.cavitated_fraction >= fr.cavitated_fraction - 1e-12);
        assert!(d < 0.1);
    }
}

#[test]
fn invalid_inputs_are_rejected_without_panics() {
    let g = SfdGeometry::paper_table2();
    assert!(matches!(
        FeSfd::new(SfdGeometry { clearance_m: 0.0, ..g }, Mesh::default(), 0.05),
        Err(SfdError::InvalidGeometry { name: "clearance_m", .. })
    ));
    assert!(matches!(
        FeSfd::new(SfdGeometry { supply_pressure_pa: -1.0, ..g }, Mesh::default(), 0.05),
        Err(SfdError::InvalidSupplyPressure(_))
    ));
    assert!(matches!(
        FeSfd::new(g, Mesh { n_circ: 31, n_axial: 10 }, 0.05),
        Err(SfdError::InvalidMesh { .. })
    ));
    assert!(matches!(
        FeSfd::new(g, Mesh { n_circ: 32, n_axial: 0 }, 0.05),
        Err(SfdError::InvalidMesh { .. })
    ));
    assert!(matches!(FeSfd::new(g, Mesh::default(), f64::NAN), Err(SfdError::InvalidRefactorFraction(_))));
    let mut sfd = FeSfd::new(g, Mesh::default(), 0.05).unwrap();
    assert!(sfd.force(f64::NAN, 0.0, 0.0, 0.0, MU).fx_n.is_nan());
    assert!(sfd.force(0.0, 0.0, 0.0, 1.0, 0.0).fx_n.is_nan());
    // Beyond the housing the film is clamped (the caller has switched it off long before).
    let f = sfd.force(1.2 * g.clearance_m, 0.0, 0.01, 0.0, MU);
    assert!(f.fx_n.is_finite() && (f.eccentricity_ratio - 1.2).abs() < 1e-12);
    assert!((eccentricity_ratio(&g, 3e-5, 4e-5) - 5e-5 / g.clearance_m).abs() < 1e-15);

    // serde: geometry and mesh deserialise from a map and reject unknown fields.
    use serde::de::value::{Error as DeError, MapDeserializer};
    let good =
        [("radius_m", 0.025), ("length_m", 0.025), ("clearance_m", 0.127e-3), ("supply_pressure_pa", 0.2e6)];
    let parsed = SfdGeometry::deserialize(MapDeserializer::<_, DeError>::new(good.into_iter())).unwrap();
    assert_eq!(parsed, g);
    let bad = [
        ("radius_m", 0.05),
        ("length_m", 0.025),
        ("clearance_m", 0.127e-3),
        ("supply_pressure_pa", 0.2e6),
        ("radius_mm", 50.0),
    ];
    assert!(SfdGeometry::deserialize(MapDeserializer::<_, DeError>::new(bad.into_iter())).is_err());
    let mesh = Mesh::deserialize(MapDeserializer::<_, DeError>::new(
        [("n_circ", 64usize), ("n_axial", 20)].into_iter(),
    ))
    .unwrap();
    assert_eq!(mesh, Mesh { n_circ: 64, n_axial: 20 });
}

#[test]
fn velocity_jacobian_matches_finite_differences() {
    let geom = SfdGeometry::paper_table2();
    let c = geom.clearance_m;
    for &(ex, ey, vx, vy) in &[
        (0.4 * c, 0.0, 0.0, 0.4 * c * 4189.0), // whirl, about a third cavitated
        (0.1 * c, -0.2 * c, 0.02, -0.01),      // general motion
        (0.0, 0.0, 1e-4, 0.0),                 // centred, no cavitation
    ] {
        let mut fe = FeSfd::new(geom, Mesh::default(), 0.0).unwrap();
        let (f0, b) = fe.force_and_velocity_jacobian(ex, ey, vx, vy, MU);
        let dv = 1e-6 * vx.hypot(vy).max(1e-3);
        let fx = fe.force(ex, ey, vx + dv, vy, MU);
        let fy = fe.force(ex, ey, vx, vy + dv, MU);
        let fd = [
            [(fx.fx_n - f0.fx_n) / dv, (fy.fx_n - f0.fx_n) / dv],
            [(fx.fy_n - f0.fy_n) / dv, (fy.fy_n - f0.fy_n) / dv],
        ];
        let scale = b.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (b[i][j] - fd[i][j]).abs() < 1e-4 * scale,
                    "state ({ex},{ey},{vx},{vy}): B[{i}][{j}] {} vs {}",
                    b[i][j],
                    fd[i][j]
                );
            }
        }
    }
}
