//! The closed-form short-bearing (Ocvirk) film, with the dynamic π-film or the full 2π-film: the
//! drop's `short_bearing` damper ([`crate::model::damper::ShortBearingSfd`]) and the reference
//! for the finite-element film.
//!
//! Ocvirk's pressure `p = 6μ ḣ (z² − L²/4) / h³` (ends at the reference pressure) is integrated
//! over the half of the film that is being squeezed (ḣ < 0, the π-film, valid for any journal
//! motion, not only circular orbits) or over the whole film (2π, no cavitation). With
//! h = c(1 − ε cos ψ) the film integrals ∫ cos²ψ/(1−ε cos ψ)³ etc. become trigonometric
//! polynomials after the Sommerfeld substitution cos γ = (cos ψ − ε)/(1 − ε cos ψ), which keeps
//! them exact and free of cancellation at ε → 0.

use super::SfdGeometry;
use std::f64::consts::TAU;

/// Which part of the film carries the Ocvirk pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FilmExtent {
    /// Only where ḣ < 0 (dynamic π-film, cavitation at ambient).
    Pi,
    /// Whole circumference (2π-film, no cavitation; pressure relative to the supply).
    Full,
}

/// The Ocvirk film force on the journal in the frame of its eccentricity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OcvirkForce {
    /// Unit vector of the eccentricity (x, y); (1, 0) for a centred journal.
    pub direction: [f64; 2],
    /// Along the eccentricity, positive outward from the damper centre [N].
    pub radial_n: f64,
    /// Along the whirl direction (positive counter-clockwise about +z) [N].
    pub tangential_n: f64,
}

impl OcvirkForce {
    /// The force in the damper's frame (fx, fy) [N].
    pub fn xy(&self) -> (f64, f64) {
        let [rx, ry] = self.direction;
        (self.radial_n * rx - self.tangential_n * ry, self.radial_n * ry + self.tangential_n * rx)
    }
}

/// The film force of a damper of journal radius R, length L and radial clearance c for the
/// journal at (x, y) moving at (vx, vy) relative to the damper centre; None for a journal at
/// rest (no force). The eccentricity ratio is clamped below 1 (the caller switches the film off
/// before that).
pub fn ocvirk_force(
    radius_m: f64,
    length_m: f64,
    clearance_m: f64,
    [x_m, y_m]: [f64; 2],
    [vx_m_s, vy_m_s]: [f64; 2],
    viscosity_pa_s: f64,
    extent: FilmExtent,
) -> Option<OcvirkForce> {
    let c = clearance_m;
    let e = (x_m * x_m + y_m * y_m).sqrt();
    let (rx, ry) = if e > 1e-14 * c { (x_m / e, y_m / e) } else { (1.0, 0.0) };
    let eps = (e / c).min(0.999_999);
    let v_r = rx * vx_m_s + ry * vy_m_s;
    let v_t = rx * vy_m_s - ry * vx_m_s;
    let a = v_r / c; // ε̇
    let b = v_t / c; // ε φ̇
    if a == 0.0 && b == 0.0 {
        return None;
    }
    let beta2 = 1.0 - eps * eps;
    let beta = beta2.sqrt();
    // Sommerfeld angles (cos γ, sin γ) of the film's ends and γ2 − γ1.
    let ((cg1, sg1), (cg2, sg2), dg) = match extent {
        FilmExtent::Pi => {
            // ḣ = −c (a cos ψ + b sin ψ): the film is squeezed where a cos ψ + b sin ψ > 0, the
            // half ψ ∈ [ψ0 − π/2, ψ0 + π/2] with (cos ψ0, sin ψ0) = (a, b)/|(a, b)|.
            let ab = (a * a + b * b).sqrt();
            let (c0, s0) = (a / ab, b / ab);
            // cos γ = (cos ψ − ε)/(1 − ε cos ψ), sin γ = β sin ψ/(1 − ε cos ψ).
            let sommerfeld = |cos_psi: f64, sin_psi: f64| {
                let d = 1.0 - eps * cos_psi;
                ((cos_psi - eps) / d, beta * sin_psi / d)
            };
            // Ends of the squeezed half: ψ1 = ψ0 − π/2 and ψ2 = ψ0 + π/2.
            let (cg1, sg1) = sommerfeld(s0, -c0);
            let (cg2, sg2) = sommerfeld(-s0, c0);
            // γ increases with ψ and ψ2 − ψ1 = π, so γ2 − γ1 ∈ (0, 2π).
            let mut dg = (sg2 * cg1 - cg2 * sg1).atan2(cg2 * cg1 + sg2 * sg1);
            if dg < 0.0 {
                dg += TAU;
            }
            ((cg1, sg1), (cg2, sg2), dg)
        }
        FilmExtent::Full => ((1.0, 0.0), (1.0, 0.0), TAU),
    };
    let icc = (0.5 * dg + 0.5 * (sg2 * cg2 - sg1 * cg1) + 2.0 * eps * (sg2 - sg1) + eps * eps * dg)
        / (beta2 * beta2 * beta);
    let isc = (0.5 * (sg2 * sg2 - sg1 * sg1) - eps * (cg2 - cg1)) / (beta2 * beta2);
    let iss = (0.5 * dg - 0.5 * (sg2 * cg2 - sg1 * cg1)) / (beta2 * beta);
    let k = viscosity_pa_s * radius_m * length_m.powi(3) / (c * c);
    Some(OcvirkForce {
        direction: [rx, ry],
        radial_n: -k * (a * icc + b * isc),
        tangential_n: -k * (a * isc + b * iss),
    })
}

fn film_xy(geom: &SfdGeometry, x: [f64; 2], v: [f64; 2], mu: f64, extent: FilmExtent) -> (f64, f64) {
    ocvirk_force(geom.radius_m, geom.length_m, geom.clearance_m, x, v, mu, extent)
        .map_or((0.0, 0.0), |f| f.xy())
}

/// Short-bearing (Ocvirk) π-film force (fx, fy) in N on the journal: p = (6μḣ/h³)(z² − L²/4)
/// relative to ambient, kept only where ḣ < 0, integrated in closed form. Any motion; ε < 1.
/// Reference for the FE film with supply = cavitation pressure.
pub fn short_bearing_pi_film(
    geom: &SfdGeometry,
    x_m: f64,
    y_m: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    viscosity_pa_s: f64,
) -> (f64, f64) {
    film_xy(geom, [x_m, y_m], [vx_m_s, vy_m_s], viscosity_pa_s, FilmExtent::Pi)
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
    film_xy(geom, [x_m, y_m], [vx_m_s, vy_m_s], viscosity_pa_s, FilmExtent::Full)
}
