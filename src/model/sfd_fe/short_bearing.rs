//! The closed-form short-bearing (Ocvirk) film, with the dynamic π-film or the full 2π-film: the
//! reference for the finite-element film.

use super::SfdGeometry;
use crate::model::planar_norm;
use std::f64::consts::PI;

/// Which part of the film carries the Ocvirk pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FilmExtent {
    /// Only where ḣ < 0 (dynamic π-film, cavitation at ambient).
    Pi,
    /// Whole circumference (2π-film, no cavitation; pressure relative to the supply).
    Full,
}

/// Sommerfeld angle γ for the film 1 − ε cos θ, continuous and increasing on all of ℝ.
fn sommerfeld_gamma(theta: f64, eps: f64) -> f64 {
    let k = (theta / (2.0 * PI)).round();
    let t = theta - 2.0 * PI * k;
    let q = ((1.0 + eps) / (1.0 - eps)).sqrt();
    2.0 * (q * (0.5 * t).tan()).atan() + 2.0 * PI * k
}

fn short_bearing(
    geom: &SfdGeometry,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    mu: f64,
    extent: FilmExtent,
) -> (f64, f64) {
    let c = geom.clearance_m;
    let e = planar_norm(x, y);
    let eps = e / c;
    if eps.is_nan() || eps >= 1.0 {
        return (f64::NAN, f64::NAN);
    }
    let (cp, sp) = if e > 1e-12 * c { (x / e, y / e) } else { (1.0, 0.0) };
    let vr = vx * cp + vy * sp;
    let vt = -vx * sp + vy * cp;
    if vr == 0.0 && vt == 0.0 {
        return (0.0, 0.0);
    }
    // ∫ p dz over the length = −μ L³ ḣ / h³, force on the journal F = −∫∫ p n R dθ dz, with
    // θ̄ from the eccentricity, h = c(1 − ε cos θ̄), ḣ = −(v_r cos θ̄ + v_t sin θ̄). After the
    // Sommerfeld substitution ∫ cosᵃ sinᵇ/(1−ε cos)³ dθ̄ (a + b = 2) are trig polynomials in γ.
    let be2 = 1.0 - eps * eps;
    let be = be2.sqrt();
    let (g1, g2) = match extent {
        FilmExtent::Pi => {
            let beta = vt.atan2(vr);
            (sommerfeld_gamma(beta - 0.5 * PI, eps), sommerfeld_gamma(beta + 0.5 * PI, eps))
        }
        FilmExtent::Full => (0.0, 2.0 * PI),
    };
    let acc = |g: f64| 0.5 * g + 0.25 * (2.0 * g).sin() + 2.0 * eps * g.sin() + eps * eps * g;
    let acs = |g: f64| 0.5 * g.sin() * g.sin() - eps * g.cos();
    let ass = |g: f64| 0.5 * g - 0.25 * (2.0 * g).sin();
    let i_cc = (acc(g2) - acc(g1)) / (be2 * be2 * be);
    let i_cs = (acs(g2) - acs(g1)) / (be2 * be2);
    let i_ss = (ass(g2) - ass(g1)) / (be2 * be);
    let kk = mu * geom.radius_m * geom.length_m.powi(3) / (c * c * c);
    let fr = -kk * (vr * i_cc + vt * i_cs);
    let ft = -kk * (vr * i_cs + vt * i_ss);
    (fr * cp - ft * sp, fr * sp + ft * cp)
}

/// Short-bearing (Ocvirk) π-film force (fx, fy) in N on the journal: p = (6μḣ/h³)(z² − L²/4)
/// relative to ambient, kept only where ḣ < 0, integrated in closed form. Any motion; ε < 1
/// (NaN otherwise). Reference for the FE film with supply = cavitation pressure.
pub fn short_bearing_pi_film(
    geom: &SfdGeometry,
    x_m: f64,
    y_m: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    viscosity_pa_s: f64,
) -> (f64, f64) {
    short_bearing(geom, x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s, FilmExtent::Pi)
}

/// Short-bearing 2π-film force (fx, fy) in N: the same pressure over the whole film, i.e. no
/// cavitation; the FE film approaches it when the supply pressure exceeds the dynamic suction.
pub fn short_bearing_full_film(
    geom: &SfdGeometry,
    x_m: f64,
    y_m: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    viscosity_pa_s: f64,
) -> (f64, f64) {
    short_bearing(geom, x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s, FilmExtent::Full)
}
