//! Squeeze-film damper forces on the catcher bearing's outer race (the damper journal).
//!
//! `short_bearing`: Ocvirk's closed-form short-bearing film over the half of the film that is
//! being squeezed (the dynamic π-film, [`crate::model::sfd_fe::ocvirk_force`]). The
//! finite-element film of the paper's Eqs. 7–12 is a separate model ([`FeFilms`]) behind the same
//! call.
//!
//! The o-ring in parallel, the switch-off above the cut-off eccentricity and the hard contact with
//! the housing are applied by the caller ([`crate::model::flywheel`]).

use crate::model::planar_norm;
use crate::model::sfd_fe::{ocvirk_force, FilmExtent};

/// Film force on the journal and the power it dissipates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FilmForce {
    pub fx_n: f64,
    pub fy_n: f64,
    /// Along the eccentricity, positive outward from the damper centre.
    pub radial_n: f64,
    /// Along the whirl direction (positive counter-clockwise about +z).
    pub tangential_n: f64,
    /// Viscous power −F·v ≥ 0 [W].
    pub power_w: f64,
}

/// Geometry and oil of a short squeeze-film damper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShortBearingSfd {
    pub radius_m: f64,
    pub length_m: f64,
    pub clearance_m: f64,
}

impl ShortBearingSfd {
    /// Film force for journal position (x, y) and velocity (vx, vy) relative to the damper centre.
    /// Requires eccentricity ratio < 1 (the caller switches the film off before that).
    pub fn force(&self, x_m: f64, y_m: f64, vx_m_s: f64, vy_m_s: f64, viscosity_pa_s: f64) -> FilmForce {
        let Some(f) = ocvirk_force(
            self.radius_m,
            self.length_m,
            self.clearance_m,
            [x_m, y_m],
            [vx_m_s, vy_m_s],
            viscosity_pa_s,
            FilmExtent::Pi,
        ) else {
            return FilmForce::default();
        };
        let (fx, fy) = f.xy();
        FilmForce {
            fx_n: fx,
            fy_n: fy,
            radial_n: f.radial_n,
            tangential_n: f.tangential_n,
            power_w: -(fx * vx_m_s + fy * vy_m_s),
        }
    }
}

/// The finite-element films of both catcher bearings, each held between solves as its
/// linearisation in the journal velocity.
///
/// Why: an FE solve costs ≈ 0.5 µs while its cavitated set holds and 15–65 µs when it must
/// re-factorise (32 × 10, `cargo bench --bench sfd`), and a drop makes ≈ 300,000 right-hand-side
/// evaluations a simulated half second (five an integration step). Between solves the film
/// force is F₀ + B (v − v₀), with B = ∂F/∂v at the last solve and its cavitated set held (exact
/// while the set does not change, because the Reynolds equation is linear in ḣ). The solve is
/// repeated at least every `interval_s` and
/// whenever the journal has moved `displacement_m` since the last one; the repeat happens at a
/// step boundary, so each integration step sees one smooth right-hand side.
pub struct FeFilms {
    pub fe: [crate::model::sfd_fe::FeSfd; 2],
    /// When present, refreshes interpolate this table of the same film instead of solving
    /// (`finite_element_table`); `fe` is then left alone.
    pub table: Option<std::sync::Arc<crate::model::sfd_table::FilmTable>>,
    held: [HeldFilm; 2],
    interval_s: f64,
    displacement_m: f64,
    rest_velocity_m_s: f64,
    /// Film solves done (one per refresh, plus two back-substitutions for B), for benchmarks.
    pub solves: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct HeldFilm {
    valid: bool,
    t_s: f64,
    x: [f64; 2],
    v: [f64; 2],
    f0: [f64; 2],
    b: [[f64; 2]; 2],
}

impl FeFilms {
    /// `rest_velocity_m_s`: a journal slower than this, held at a solve where it was also slower,
    /// is at rest and its held film exact, so the interval does not apply to it.
    pub fn new(
        fe: [crate::model::sfd_fe::FeSfd; 2],
        interval_s: f64,
        displacement_m: f64,
        rest_velocity_m_s: f64,
    ) -> Self {
        Self {
            fe,
            table: None,
            held: [HeldFilm::default(); 2],
            interval_s,
            displacement_m,
            rest_velocity_m_s,
            solves: 0,
        }
    }

    /// Whether film j's held linearisation is due for a new solve at journal position x and
    /// velocity v. The interval bounds the error of the held cavitated set while the squeeze
    /// velocity turns; a journal at rest then and now (a levitated rotor leaves the catcher
    /// bearings untouched) has nothing to bound, so it is not re-solved until it moves.
    pub fn due(&self, j: usize, t_s: f64, x: [f64; 2], v: [f64; 2]) -> bool {
        let h = &self.held[j];
        if !h.valid || planar_norm(x[0] - h.x[0], x[1] - h.x[1]) > self.displacement_m {
            return true;
        }
        let rest = |v: [f64; 2]| planar_norm(v[0], v[1]) < self.rest_velocity_m_s;
        t_s - h.t_s >= self.interval_s && !(rest(v) && rest(h.v))
    }

    /// Solves film j at (x, v) and its velocity derivative (with the cavitated set held); holds
    /// the result.
    pub fn refresh(&mut self, j: usize, t_s: f64, x: [f64; 2], v: [f64; 2], viscosity_pa_s: f64) {
        let (f0, b) = match &self.table {
            Some(t) => t.force_and_velocity_jacobian(x[0], x[1], v[0], v[1], viscosity_pa_s),
            None => {
                let (f, b) = self.fe[j].force_and_velocity_jacobian(x[0], x[1], v[0], v[1], viscosity_pa_s);
                ([f.fx_n, f.fy_n], b)
            }
        };
        self.solves += 1;
        self.held[j] = HeldFilm { valid: true, t_s, x, v, f0, b };
    }

    /// ∂F/∂v of film j's held linearisation [N s/m], if one is held: the linear part an IMEX
    /// integrator may treat implicitly (constant until the next refresh).
    pub fn held_velocity_jacobian(&self, j: usize) -> Option<[[f64; 2]; 2]> {
        self.held[j].valid.then_some(self.held[j].b)
    }

    /// The held film force of bearing j at journal velocity v.
    #[inline]
    pub fn force(&self, j: usize, x: [f64; 2], v: [f64; 2]) -> FilmForce {
        let h = &self.held[j];
        let dv = [v[0] - h.v[0], v[1] - h.v[1]];
        let fx = h.f0[0] + h.b[0][0] * dv[0] + h.b[0][1] * dv[1];
        let fy = h.f0[1] + h.b[1][0] * dv[0] + h.b[1][1] * dv[1];
        let e = planar_norm(x[0], x[1]);
        let (rx, ry) = if e > 0.0 { (x[0] / e, x[1] / e) } else { (1.0, 0.0) };
        FilmForce {
            fx_n: fx,
            fy_n: fy,
            radial_n: fx * rx + fy * ry,
            tangential_n: fy * rx - fx * ry,
            power_w: -(fx * v[0] + fy * v[1]),
        }
    }
}

/// The film model of the catcher bearings' dampers.
pub enum FilmModel {
    Short(ShortBearingSfd),
    FiniteElement(Box<FeFilms>),
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    fn sfd() -> ShortBearingSfd {
        ShortBearingSfd { radius_m: 0.05, length_m: 0.025, clearance_m: 0.127e-3 }
    }

    /// Direct quadrature of the π-film integrals, the definition the closed form must match.
    fn quadrature(s: &ShortBearingSfd, x: f64, y: f64, vx: f64, vy: f64, mu: f64) -> (f64, f64) {
        let n = 200_000;
        let (mut fx, mut fy) = (0.0, 0.0);
        for i in 0..n {
            let th = (i as f64 + 0.5) * TAU / n as f64;
            let h = s.clearance_m - x * th.cos() - y * th.sin();
            let hdot = -vx * th.cos() - vy * th.sin();
            if hdot < 0.0 {
                // ∫ p dz = −μ L³ ḣ / h³; force on the journal is −∫ p n dA.
                let pz = -mu * s.length_m.powi(3) * hdot / h.powi(3);
                fx -= pz * th.cos() * s.radius_m * TAU / n as f64;
                fy -= pz * th.sin() * s.radius_m * TAU / n as f64;
            }
        }
        (fx, fy)
    }

    #[test]
    fn closed_form_matches_quadrature_for_general_motion() {
        let s = sfd();
        for &(x, y, vx, vy) in &[
            (30e-6, -20e-6, 0.01, 0.02),
            (80e-6, 40e-6, -0.05, 0.01),
            (0.0, 0.0, 0.01, -0.003),
            (-60e-6, 70e-6, 0.0, -0.02),
        ] {
            let f = s.force(x, y, vx, vy, 0.0305);
            let (qx, qy) = quadrature(&s, x, y, vx, vy, 0.0305);
            let scale = planar_norm(qx, qy);
            assert!((f.fx_n - qx).abs() < 1e-6 * scale, "fx {} vs {}", f.fx_n, qx);
            assert!((f.fy_n - qy).abs() < 1e-6 * scale, "fy {} vs {}", f.fy_n, qy);
            assert!(f.power_w >= 0.0);
        }
    }

    #[test]
    fn circular_centred_orbit_matches_classic_pi_film() {
        // Classic π-film results for a circular centred orbit (Vance, *Rotordynamics of
        // Turbomachinery*, §6): F_t = −μRL³/c² εω π/(2(1−ε²)^1.5), F_r = −μRL³/c² εω 2ε/(1−ε²)².
        let s = sfd();
        let (eps, w, mu) = (0.5, 500.0, 0.0305);
        let e = eps * s.clearance_m;
        let f = s.force(e, 0.0, 0.0, e * w, mu);
        let k = mu * s.radius_m * s.length_m.powi(3) / s.clearance_m.powi(2);
        let ft = -k * eps * w * PI / (2.0 * (1.0 - eps * eps).powf(1.5));
        let fr = -k * eps * w * 2.0 * eps / (1.0 - eps * eps).powi(2);
        assert!((f.tangential_n - ft).abs() < 1e-9 * ft.abs());
        assert!((f.radial_n - fr).abs() < 1e-9 * fr.abs());
    }
}
