//! What the temperatures do to the bearing: the thermal growths of the races and the balls, the
//! thermally induced ball load (Eqs. 18-21), and the damper oil's viscosity (Sec. 2.2).

use super::params::{RingExpansionModel, ThermalParams};

/// Area-mean rise of an annulus `a..b` whose rise varies linearly from `dt_a` to `dt_b`.
fn linear_ring_mean_rise(a: f64, b: f64, dt_a: f64, dt_b: f64) -> f64 {
    (dt_a * (2.0 * a + b) + dt_b * (2.0 * b + a)) / (3.0 * (a + b))
}

fn ring_factor(params: &ThermalParams) -> f64 {
    match params.ring_expansion_model {
        RingExpansionModel::FreeEnds => 1.0,
        RingExpansionModel::AxiallyRestrained => 1.0 + params.race_poisson_ratio,
    }
}

/// Radial growth (m) of the outer raceway `r_e` (Eq. 18): outer race + journal as one thick ring
/// from `r_e` (rise `dt_le_c`) to `r_j` (rise `dt_j_c`), linear profile between.
pub fn outer_race_expansion_m(params: &ThermalParams, dt_le_c: f64, dt_j_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_e_m
        * linear_ring_mean_rise(g.r_e_m, g.r_j_m, dt_le_c, dt_j_c)
}

/// Radial growth (m) of the inner RACEWAY `r_i` (Eq. 19 with the `r_i` prefactor, `docs/thermal.md`):
/// inner ring from `r_s` (rise `dt_i_c`) to `r_i` (rise `dt_li_c`).
pub fn inner_race_expansion_m(params: &ThermalParams, dt_i_c: f64, dt_li_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_i_m
        * linear_ring_mean_rise(g.r_s_m, g.r_i_m, dt_i_c, dt_li_c)
}

/// Radial growth (m) of the inner-race BORE `r_s`: Eq. 19 as printed (its `r_s` prefactor);
/// it widens the rotor/race clearance.
pub fn inner_race_bore_expansion_m(params: &ThermalParams, dt_i_c: f64, dt_li_c: f64) -> f64 {
    let g = params.geometry();
    ring_factor(params)
        * params.race_expansion_per_k
        * g.r_s_m
        * linear_ring_mean_rise(g.r_s_m, g.r_i_m, dt_i_c, dt_li_c)
}

/// Radius growth (m) of a ball, `xi_b r_b dT_b` (Eq. 20, `zeta_b` read as `xi_b`).
pub fn ball_expansion_m(params: &ThermalParams, dt_b_c: f64) -> f64 {
    params.ball_expansion_per_k * 0.5 * params.ball_diameter_m * dt_b_c
}

/// Relative expansion (m) `eps = eps_b + 0.5 (eps_i - eps_e) cos(alpha)` (text after Eq. 21):
/// half the ball/raceway interference along the contact line, i.e. the approach at EACH of the
/// two contacts when they share it equally. Takes cos α, precomputed by callers because this runs
/// in every right-hand-side evaluation.
pub fn relative_expansion_m(ball_m: f64, inner_m: f64, outer_m: f64, cos_contact_angle: f64) -> f64 {
    ball_m + 0.5 * (inner_m - outer_m) * cos_contact_angle
}

/// Thermally induced ball load (N) `F = k eps^1.5` (Eq. 21); zero for `eps <= 0`. `k`
/// (N/m^1.5) must be the stiffness of ONE ball/race contact, consistent with `eps` being the
/// per-contact approach (equivalently `k = 2^1.5 K_n` for the series stiffness `K_n` of the
/// ball's two contacts against the total interference `2 eps`).
pub fn thermally_induced_load_n(contact_stiffness_n_per_m1p5: f64, relative_expansion_m: f64) -> f64 {
    if relative_expansion_m <= 0.0 {
        0.0
    } else {
        contact_stiffness_n_per_m1p5 * relative_expansion_m * relative_expansion_m.sqrt()
    }
}

/// Damper-oil viscosity (Pa s) after a rise `dt_c`: `mu_i exp(-beta dT)` (Sec. 2.2).
pub fn oil_viscosity_pa_s(mu_initial_pa_s: f64, beta_per_c: f64, dt_c: f64) -> f64 {
    mu_initial_pa_s * (-beta_per_c * dt_c).exp()
}
