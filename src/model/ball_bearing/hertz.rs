//! Hertz point contact of a ball on a raceway in closed form: the Hamrock–Brewe approximations
//! of the contact stiffness, and the curvature sums of a ball in an angular-contact groove.

use super::{BallBearingParams, BearingError};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Result of the Hertz point-contact calculation for one ball/raceway contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HertzContact {
    /// K in Q = K delta^1.5 (N/m^1.5).
    pub stiffness_n_per_m1_5: f64,
    /// Ellipticity k = a/b (transverse over rolling semi-axis) (-).
    pub ellipticity: f64,
    /// Complete elliptic integral of the first kind (Hamrock–Brewe approximation) (-).
    pub elliptic_integral_first_kind: f64,
    /// Complete elliptic integral of the second kind (Hamrock–Brewe approximation) (-).
    pub elliptic_integral_second_kind: f64,
    /// Curvature sum R: 1/R = 1/R_x + 1/R_y (m).
    pub curvature_sum_radius_m: f64,
    /// Radius ratio alpha_r = R_y / R_x (-).
    pub radius_ratio: f64,
}

/// Hamrock's effective modulus E' = 2 / ((1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b) (Pa).
pub fn effective_modulus_pa(e_a_pa: f64, nu_a: f64, e_b_pa: f64, nu_b: f64) -> f64 {
    2.0 / ((1.0 - nu_a * nu_a) / e_a_pa + (1.0 - nu_b * nu_b) / e_b_pa)
}

/// Hertz point contact of two bodies with effective radii `radius_x_m` (rolling direction)
/// and `radius_y_m` (transverse), `radius_y_m >= radius_x_m` as for a ball in a groove.
/// Uses the Hamrock–Brewe (1983) approximations k = alpha_r^(2/pi),
/// E = 1 + (pi/2 - 1)/alpha_r, F = pi/2 + (pi/2 - 1) ln alpha_r, and
/// delta = F [ 9/(2 E R) (Q/(pi k E'))^2 ]^(1/3), i.e. K = pi k E' sqrt(2 E R / 9) / F^1.5.
pub fn hertz_point_contact(
    radius_x_m: f64,
    radius_y_m: f64,
    effective_modulus_pa: f64,
) -> Result<HertzContact, BearingError> {
    if !(radius_x_m.is_finite() && radius_x_m > 0.0) {
        return Err(BearingError::InvalidInput { what: "radius_x_m", reason: "must be finite and > 0" });
    }
    if !(radius_y_m.is_finite() && radius_y_m >= radius_x_m) {
        return Err(BearingError::InvalidInput {
            what: "radius_y_m",
            reason: "must be finite and >= radius_x_m",
        });
    }
    if !(effective_modulus_pa.is_finite() && effective_modulus_pa > 0.0) {
        return Err(BearingError::InvalidInput {
            what: "effective_modulus_pa",
            reason: "must be finite and > 0",
        });
    }
    let alpha_r = radius_y_m / radius_x_m;
    let r = 1.0 / (1.0 / radius_x_m + 1.0 / radius_y_m);
    let q = FRAC_PI_2 - 1.0;
    let k = alpha_r.powf(2.0 / PI);
    let e2 = 1.0 + q / alpha_r;
    let f1 = FRAC_PI_2 + q * alpha_r.ln();
    let stiffness = PI * k * effective_modulus_pa * (2.0 * e2 * r / 9.0).sqrt() / f1.powf(1.5);
    Ok(HertzContact {
        stiffness_n_per_m1_5: stiffness,
        ellipticity: k,
        elliptic_integral_first_kind: f1,
        elliptic_integral_second_kind: e2,
        curvature_sum_radius_m: r,
        radius_ratio: alpha_r,
    })
}

/// Which raceway of the bearing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Raceway {
    Inner,
    Outer,
}

/// Effective radii (R_x rolling direction, R_y transverse) of the ball/raceway contact at
/// contact angle `contact_angle_rad` (Harris' curvature sums: ball 2/D in both planes; race
/// +-2 cos(a)/(d_m -+ D cos a) circumferentially (Meusnier: the normal is tilted by a from the
/// radius), -1/(f D) across the groove).
pub fn raceway_radii_m(params: &BallBearingParams, raceway: Raceway, contact_angle_rad: f64) -> (f64, f64) {
    let d = params.ball_diameter_m;
    let dm = params.pitch_diameter_m;
    let c = contact_angle_rad.cos();
    let (race_x, f) = match raceway {
        Raceway::Inner => (2.0 * c / (dm - d * c), params.inner_groove_curvature_ratio),
        Raceway::Outer => (-2.0 * c / (dm + d * c), params.outer_groove_curvature_ratio),
    };
    let inv_rx = 2.0 / d + race_x;
    let inv_ry = 2.0 / d - 1.0 / (f * d);
    (1.0 / inv_rx, 1.0 / inv_ry)
}

/// Hertz contact of a ball on the given raceway at the free contact angle (see module doc).
pub fn raceway_contact(params: &BallBearingParams, raceway: Raceway) -> Result<HertzContact, BearingError> {
    params.validate()?;
    let (rx, ry) = raceway_radii_m(params, raceway, params.contact_angle_deg.to_radians());
    let e = effective_modulus_pa(
        params.ball_youngs_modulus_pa,
        params.ball_poisson_ratio,
        params.race_youngs_modulus_pa,
        params.race_poisson_ratio,
    );
    hertz_point_contact(rx, ry, e)
}
