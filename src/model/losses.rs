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
/// added to `equivalent_load_n`) [N m]. f1 = z (P0/C0)^y with P0 taken as the equivalent load.
pub fn load_drag_torque_n_m(p: &LossParams, pitch_diameter_m: f64, equivalent_load_n: f64) -> f64 {
    let f = equivalent_load_n.max(0.0);
    if f == 0.0 {
        return 0.0;
    }
    let f1 = p.f1_z * pow_positive(f / p.static_load_rating_n, p.f1_y);
    f1 * f * pitch_diameter_m * 1e3 * 1e-3
}

/// Palmgren's equivalent load F_β of an angular-contact ball bearing:
/// max(0.9 F_a cot α − 0.1 F_r, F_r) (Harris & Kotzalas); takes cot α, precomputed by callers
/// because this runs in every right-hand-side evaluation.
pub fn angular_contact_equivalent_load_n(axial_n: f64, radial_n: f64, cot_contact_angle: f64) -> f64 {
    (0.9 * axial_n.max(0.0) * cot_contact_angle - 0.1 * radial_n.abs()).max(radial_n.abs())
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
    /// f1 = 0.001 (298.8/3000)^0.33 = 4.671e-4, T_l = f1 F_β d_m = 4.671e-4 · 298.8 · 26 = 3.629 N mm.
    #[test]
    fn load_drag_of_a_preloaded_row() {
        let p = lp();
        let cot = 1.0 / 15f64.to_radians().tan();
        let f = angular_contact_equivalent_load_n(88.96, 0.0, cot);
        assert!((f - 298.8).abs() < 0.05, "{f}");
        let t = load_drag_torque_n_m(&p, 26e-3, f);
        assert!((t - 3.629e-3).abs() < 0.002e-3, "{t}");
        // A radial load above the axial term takes over: F_β = F_r.
        assert_eq!(angular_contact_equivalent_load_n(0.0, 500.0, cot), 500.0);
        assert_eq!(load_drag_torque_n_m(&p, 26e-3, 0.0), 0.0);
    }
}
