//! Bearing drag torque (Palmgren, Eqs. 13–14) and rub power (Eq. 15).
//!
//! Palmgren's empirical forms are dimensional: with the pitch diameter d_m in **mm**, loads in N,
//! ν0 in cSt and n in rev/min they give torque in **N mm** (Harris & Kotzalas, *Essential
//! Concepts of Bearing Technology*, §"Friction torque"). The functions here take SI inputs,
//! convert to Palmgren's units inside, and return N m.

use crate::model::params::LossParams;
use crate::model::pow_positive;

/// Viscous (lubricant) drag torque of one bearing, Eq. 14 [N m].
pub fn viscous_drag_torque_n_m(p: &LossParams, pitch_diameter_m: f64, speed_rad_s: f64) -> f64 {
    let d_mm = pitch_diameter_m * 1e3;
    let n_rpm = speed_rad_s.abs() * 60.0 / std::f64::consts::TAU;
    let vn = p.lubricant_viscosity_cst * n_rpm;
    let t_nmm = if vn > 2000.0 {
        // Not cbrt: glibc's is slower than pow here.
        1e-7 * p.f0 * pow_positive(vn, 2.0 / 3.0) * d_mm.powi(3)
    } else {
        160e-7 * p.f0 * d_mm.powi(3)
    };
    t_nmm * 1e-3
}

/// Load-dependent drag torque of one bearing, Eq. 13 (Eq. 22 once the thermally induced load is
/// added to both loads) [N m]: `f1 F_β d_m` with Palmgren's load factor f1 = z (P0/C0)^y set by
/// the static equivalent load `static_load_n` (P0) and the torque carried by the equivalent load
/// `equivalent_load_n` (F_β). Harris & Kotzalas define f1 on P0, the load of the static rating,
/// not on F_β: for an angular-contact row F_β = 0.9 F_a cot α is 7.3 times P0 = 0.46 F_a at 15°.
pub fn load_drag_torque_n_m(
    p: &LossParams,
    pitch_diameter_m: f64,
    static_load_n: f64,
    equivalent_load_n: f64,
) -> f64 {
    let f = equivalent_load_n.max(0.0);
    let p0 = static_load_n.max(0.0);
    if f == 0.0 || p0 == 0.0 {
        return 0.0;
    }
    let f1 = p.f1_z * pow_positive(p0 / p.static_load_rating_n, p.f1_y);
    f1 * f * pitch_diameter_m * 1e3 * 1e-3
}

/// Static equivalent load P0 of one angular-contact ball-bearing row, max(0.5 F_r + Y0 F_a, F_r)
/// (ISO 76), with Y0 = `axial_factor`.
pub fn angular_contact_static_load_n(axial_n: f64, radial_n: f64, axial_factor: f64) -> f64 {
    (0.5 * radial_n.abs() + axial_factor * axial_n.max(0.0)).max(radial_n.abs())
}

/// Palmgren's equivalent load F_β of an angular-contact ball bearing:
/// max(0.9 F_a cot α − 0.1 F_r, F_r) (Harris & Kotzalas); takes cot α, precomputed by callers
/// because this runs in every right-hand-side evaluation.
pub fn angular_contact_equivalent_load_n(axial_n: f64, radial_n: f64, cot_contact_angle: f64) -> f64 {
    (0.9 * axial_n.max(0.0) * cot_contact_angle - 0.1 * radial_n.abs()).max(radial_n.abs())
}

/// Axial loads of the two rows of a preloaded DB (back-to-back) duplex pair carrying an external
/// thrust `thrust_n` on its inner ring [N]: `[loaded row, unloaded row]`.
///
/// Each row's axial load-deflection is Hertzian, F = K δ^1.5 (point contacts at a near-constant
/// contact angle; Harris & Kotzalas, *Essential Concepts of Bearing Technology*, §"Preloading").
/// The preload sets both rows at δ₀ with K δ₀^1.5 = F_a; a thrust moves the inner ring by x, one
/// row to δ₀ + x and the other to δ₀ − x, with T = F_a [(1 + u)^1.5 − (1 − u)^1.5], u = x/δ₀.
/// The second row unloads at u = 1, T = 2^1.5 F_a ≈ 2.83 F_a; beyond it the first row carries
/// the whole thrust. A pull (T < 0) is carried by the other row alike, so only |T| matters here.
pub fn duplex_row_axial_loads_n(preload_n: f64, thrust_n: f64) -> [f64; 2] {
    let fa = preload_n.max(0.0);
    let t = thrust_n.abs();
    if fa == 0.0 {
        return [t, 0.0];
    }
    let r = t / fa;
    if r >= 2.0 * std::f64::consts::SQRT_2 {
        return [t, 0.0];
    }
    if r == 0.0 {
        return [fa, fa];
    }
    // g(u) = (1+u)^1.5 − (1−u)^1.5 − r is increasing and concave on [0, 1] (g'' ≤ 0 there): from
    // u = 1 (g ≥ 0) the first Newton step lands at or left of the root, and every later one
    // climbs to it from below.
    let mut u = 1.0_f64;
    for _ in 0..40 {
        // u stays in [0, 1] (clamped below), so both roots are real.
        let (a, b) = ((1.0 + u).sqrt(), (1.0 - u).sqrt());
        let g = (1.0 + u) * a - (1.0 - u) * b - r;
        let dg = 1.5 * (a + b);
        let step = g / dg;
        u = (u - step).clamp(0.0, 1.0);
        if step.abs() < 1e-13 {
            break;
        }
    }
    let up = (1.0 + u) * (1.0 + u).sqrt();
    let dn = (1.0 - u) * (1.0 - u).sqrt();
    [fa * up, fa * dn]
}

/// Load-dependent (Palmgren) drag torque of a DB duplex pair, Eqs. 13 and 22 summed over its two
/// rows [N m]. Each row's Eq. 13 load F_β is Palmgren's equivalent load of that row's axial load
/// (the preload and its share of the thrust, [`duplex_row_axial_loads_n`]) and its half of the
/// radial load; Eq. 22 adds the thermally induced load `induced_n` to each row.
pub fn duplex_load_drag_torque_n_m(
    p: &LossParams,
    pitch_diameter_m: f64,
    cot_contact_angle: f64,
    preload_n: f64,
    thrust_n: f64,
    radial_n: f64,
    induced_n: f64,
) -> f64 {
    let rows = duplex_row_axial_loads_n(preload_n, thrust_n);
    let fr = 0.5 * radial_n.abs();
    let row = |fa: f64| {
        load_drag_torque_n_m(
            p,
            pitch_diameter_m,
            angular_contact_static_load_n(fa, fr, p.static_axial_factor) + induced_n,
            angular_contact_equivalent_load_n(fa, fr, cot_contact_angle) + induced_n,
        )
    };
    if rows[0] == rows[1] {
        // No thrust: both rows alike, one evaluation (this runs in every right-hand side).
        2.0 * row(rows[0])
    } else {
        row(rows[0]) + row(rows[1])
    }
}

/// Smooth sign used to fade a Coulomb-like drag torque through zero speed.
#[inline]
pub fn smooth_sign(speed_rad_s: f64, regularisation_rad_s: f64) -> f64 {
    let x = speed_rad_s / regularisation_rad_s;
    // tanh(20) rounds to 1 in f64: skip the call for the usual case of a spinning race.
    if x.abs() > 20.0 {
        x.signum()
    } else {
        x.tanh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lp() -> LossParams {
        LossParams {
            f0: 1.5,
            lubricant_viscosity_cst: 22.0,
            f1_z: 0.001,
            f1_y: 0.33,
            static_load_rating_n: 3000.0,
            static_axial_factor: 0.46,
            regularisation_speed_rad_s: 1.0,
        }
    }

    fn rad_s(rpm: f64) -> f64 {
        rpm * std::f64::consts::TAU / 60.0
    }

    /// Both regimes of Eq. 14, in Palmgren's units (d_m in mm → N mm), worked by hand:
    /// ν0 n = 22 cSt × 40,000 rev/min = 880,000 > 2000:
    ///   T_v = 1e-7 · 1.5 · 880,000^(2/3) · 26³ = 1e-7 · 1.5 · 9183.1 · 17,576 = 24.21 N mm;
    /// ν0 n = 22 × 50 = 1100 ≤ 2000: T_v = 160e-7 · 1.5 · 17,576 = 0.4218 N mm.
    /// (No published worked example of this form was reachable here; the numbers are a hand
    /// computation, and the two branches must meet at ν0 n = 2000 to within 2000^(2/3)/160.)
    #[test]
    fn viscous_drag_in_both_regimes_of_eq14() {
        let p = lp();
        let t_fast = viscous_drag_torque_n_m(&p, 26e-3, rad_s(40_000.0));
        assert!((t_fast - 24.21e-3).abs() < 0.01e-3, "{t_fast}");
        let t_slow = viscous_drag_torque_n_m(&p, 26e-3, rad_s(50.0));
        assert!((t_slow - 0.4218e-3).abs() < 0.0001e-3, "{t_slow}");
        // Either sign of speed, same torque magnitude.
        assert_eq!(viscous_drag_torque_n_m(&p, 26e-3, -rad_s(40_000.0)), t_fast);
        // Continuity at ν0 n = 2000 (n = 2000/22 rev/min).
        let n0 = 2000.0 / 22.0;
        let below = viscous_drag_torque_n_m(&p, 26e-3, rad_s(n0 * 0.999_999));
        let above = viscous_drag_torque_n_m(&p, 26e-3, rad_s(n0 * 1.000_001));
        assert!((above / below - 2000f64.powf(2.0 / 3.0) / 160.0).abs() < 1e-5);
    }

    /// Eq. 13 for the preloaded angular-contact row: F_β = 0.9 · 88.96 · cot 15° = 298.8 N,
    /// P0 = 0.46 · 88.96 = 40.92 N, f1 = 0.001 (40.92/3000)^0.33 = 2.424e-4,
    /// T_l = f1 F_β d_m = 2.424e-4 · 298.8 · 26 = 1.883 N mm.
    #[test]
    fn load_drag_of_a_preloaded_row() {
        let p = lp();
        let cot = 1.0 / 15f64.to_radians().tan();
        let f = angular_contact_equivalent_load_n(88.96, 0.0, cot);
        assert!((f - 298.8).abs() < 0.05, "{f}");
        let p0 = angular_contact_static_load_n(88.96, 0.0, p.static_axial_factor);
        assert!((p0 - 40.92).abs() < 0.005, "{p0}");
        let t = load_drag_torque_n_m(&p, 26e-3, p0, f);
        assert!((t - 1.883e-3).abs() < 0.001e-3, "{t}");
        // A radial load above the axial term takes over: F_β = F_r, and P0 = F_r too.
        assert_eq!(angular_contact_equivalent_load_n(0.0, 500.0, cot), 500.0);
        assert_eq!(angular_contact_static_load_n(0.0, 500.0, 0.46), 500.0);
        assert_eq!(angular_contact_static_load_n(100.0, 500.0, 0.46), 500.0);
        assert_eq!(angular_contact_static_load_n(1000.0, 500.0, 0.46), 710.0);
        assert_eq!(load_drag_torque_n_m(&p, 26e-3, p0, 0.0), 0.0);
    }

    /// The DB pair's rows under thrust: the loads satisfy the Hertzian compatibility they are
    /// solved from, sum to the thrust's balance (F₁ − F₂ = T), and the second row unloads exactly
    /// at T = 2^1.5 F_a (Harris & Kotzalas' preload chart: "about 2.83 times the preload").
    #[test]
    fn duplex_rows_share_a_thrust_until_one_unloads() {
        let fa = 88.96;
        assert_eq!(duplex_row_axial_loads_n(fa, 0.0), [fa, fa]);
        for t in [1.0, 10.0, 50.0, 100.0, 200.0, 250.0, 251.0] {
            let [f1, f2] = duplex_row_axial_loads_n(fa, t);
            assert!((f1 - f2 - t).abs() < 1e-9 * fa, "{t}: {f1} − {f2}");
            // Same inner-ring displacement from both rows: δ₀ + x and δ₀ − x sum to 2δ₀.
            let d = (f1 / fa).powf(2.0 / 3.0) + (f2 / fa).powf(2.0 / 3.0);
            assert!((d - 2.0).abs() < 1e-9, "{t}: {d}");
        }
        // Small thrust: the linearised split is even (each row ± T/2).
        let [f1, _] = duplex_row_axial_loads_n(fa, 1e-3);
        assert!((f1 - fa - 0.5e-3).abs() < 1e-9);
        let t_un = 2f64.powf(1.5) * fa;
        let [_, f2] = duplex_row_axial_loads_n(fa, t_un * (1.0 - 1e-9));
        assert!(f2 < 1e-6 * fa, "{f2}");
        assert_eq!(duplex_row_axial_loads_n(fa, 2.0 * t_un), [2.0 * t_un, 0.0]);
        assert_eq!(duplex_row_axial_loads_n(fa, -100.0), duplex_row_axial_loads_n(fa, 100.0));
    }

    /// Eq. 13 with the preload in each row's load: the pair's drag rises with preload at a given
    /// speed, radial load and thrust (the trend of the paper's preload study), by f1 F ∝ F^1.33
    /// while the axial terms of both P0 and F_β govern: 4× the preload is 4^1.33 = 6.3× the load torque. Past the
    /// thrust that unloads a row (2^1.5 F_a) the loaded row carries it all, whatever the preload.
    #[test]
    fn pair_drag_rises_with_preload() {
        let p = lp();
        let cot = 1.0 / 15f64.to_radians().tan();
        for (radial, thrust) in [(0.0, 0.0), (1000.0, 0.0), (0.0, 200.0), (800.0, 240.0)] {
            let mut last = 0.0;
            for preload in [88.96, 222.41, 355.86] {
                let t = duplex_load_drag_torque_n_m(&p, 26e-3, cot, preload, thrust, radial, 0.0);
                assert!(t > last, "preload {preload} N, radial {radial} N, thrust {thrust} N: {t} ≤ {last}");
                last = t;
            }
        }
        let t1 = duplex_load_drag_torque_n_m(&p, 26e-3, cot, 88.96, 0.0, 0.0, 0.0);
        assert!((t1 - 2.0 * 1.883e-3).abs() < 0.002e-3, "{t1}");
        let t4 = duplex_load_drag_torque_n_m(&p, 26e-3, cot, 4.0 * 88.96, 0.0, 0.0, 0.0);
        assert!((t4 / t1 - 4f64.powf(1.33)).abs() < 1e-9, "{}", t4 / t1);
        let past = |preload: f64| duplex_load_drag_torque_n_m(&p, 26e-3, cot, preload, 900.0, 800.0, 0.0);
        assert_eq!(past(88.96), past(222.41));
        assert!(past(355.86) > past(222.41));
    }
}
