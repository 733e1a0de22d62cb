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
/// while the set does not change, because the Reynolds equation is linear in ḣ).
///
/// The damper is axisymmetric (its supply is the two film ends, the same all round), so its film
/// turns with the journal: F(R x, R v) = R F(x, v) for any rotation R about the damper's axis,
/// and the FE mesh follows the attitude so that the discrete film has the same symmetry. The held
/// film is therefore carried round with the journal: at a position turned by R from the solve's,
/// the force is R [F₀ + B (Rᵀ v − v₀)]. On a circular whirl at steady speed that is the exact
/// film without a new solve; what changes it is a change of |e| or of the velocity seen from the
/// journal. The solve is repeated when that velocity has changed by `velocity_fraction` of the
/// held speed (what moves the held cavitated set), whenever |e| has changed by `displacement_m`
/// since the last one (the displacement itself when the journal was held within `displacement_m`
/// of the centre, where its attitude means nothing), and at least every `interval_s`; the repeat
/// happens at a step boundary, so each integration step sees one smooth right-hand side.
pub struct FeFilms {
    pub fe: [crate::model::sfd_fe::FeSfd; 2],
    /// When present, refreshes interpolate this table of the same film instead of solving
    /// (`finite_element_table`); `fe` is then left alone.
    pub table: Option<std::sync::Arc<crate::model::sfd_table::FilmTable>>,
    held: [HeldFilm; 2],
    interval_s: f64,
    displacement_m: f64,
    velocity_fraction: f64,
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
    /// |x| at the solve.
    e_m: f64,
    /// Whether the held film is carried round with the journal (held away from the centre).
    turns: bool,
}

impl HeldFilm {
    /// The rotation R from the held attitude to the one at x, |x| = e (cos, sin), identity when
    /// either is undefined.
    #[inline]
    fn turn_to(&self, x: [f64; 2], e: f64) -> (f64, f64) {
        if self.turns && e > 0.0 {
            let k = 1.0 / (e * self.e_m);
            ((self.x[0] * x[0] + self.x[1] * x[1]) * k, (self.x[0] * x[1] - self.x[1] * x[0]) * k)
        } else {
            (1.0, 0.0)
        }
    }
}

impl FeFilms {
    /// `velocity_fraction`: a change of the journal's velocity, seen from its attitude, by this
    /// fraction of its speed at the last solve makes a solve due (0: only the interval).
    /// `rest_velocity_m_s`: a journal slower than this, held at a solve where it was also slower,
    /// is at rest and its held film exact, so neither the interval nor the velocity applies to it.
    pub fn new(
        fe: [crate::model::sfd_fe::FeSfd; 2],
        interval_s: f64,
        displacement_m: f64,
        velocity_fraction: f64,
        rest_velocity_m_s: f64,
    ) -> Self {
        Self {
            fe,
            table: None,
            held: [HeldFilm::default(); 2],
            interval_s,
            displacement_m,
            velocity_fraction,
            rest_velocity_m_s,
            solves: 0,
        }
    }

    /// Whether film j's held linearisation is due for a new solve at journal position x and
    /// velocity v. The held film is exact while |e| and its cavitated set stay; the set follows
    /// the squeeze velocity seen from the journal, so a solve falls due when that velocity has
    /// turned or changed by `velocity_fraction` of the held speed, when |e| has moved by
    /// `displacement_m`, and at the latest after `interval_s`. A journal at rest then and now (a
    /// levitated rotor leaves the catcher bearings untouched) has nothing to bound, so it is not
    /// re-solved until it moves.
    pub fn due(&self, j: usize, t_s: f64, x: [f64; 2], v: [f64; 2]) -> bool {
        let h = &self.held[j];
        if !h.valid {
            return true;
        }
        let e = planar_norm(x[0], x[1]);
        let moved = if h.e_m > self.displacement_m {
            (e - h.e_m).abs()
        } else {
            planar_norm(x[0] - h.x[0], x[1] - h.x[1])
        };
        if moved > self.displacement_m {
            return true;
        }
        let rest = |v: [f64; 2]| planar_norm(v[0], v[1]) < self.rest_velocity_m_s;
        if rest(v) && rest(h.v) {
            return false;
        }
        if t_s - h.t_s >= self.interval_s {
            return true;
        }
        if self.velocity_fraction <= 0.0 {
            return false;
        }
        let (c, s) = h.turn_to(x, e);
        let dv = [c * v[0] + s * v[1] - h.v[0], -s * v[0] + c * v[1] - h.v[1]];
        planar_norm(dv[0], dv[1])
            > self.velocity_fraction * planar_norm(h.v[0], h.v[1]).max(self.rest_velocity_m_s)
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
        let e_m = planar_norm(x[0], x[1]);
        // Turned with the journal only away from the centre (the displacement criterion of
        // `due` then also measures |e|).
        let turns = e_m > self.displacement_m;
        self.held[j] = HeldFilm { valid: true, t_s, x, v, f0, b, e_m, turns };
    }

    /// ∂F/∂v of film j's held linearisation [N s/m], if one is held: the linear part an IMEX
    /// integrator may treat implicitly (constant until the next refresh). It is the film's
    /// derivative at the solve's attitude; carried round with the journal the film's is R B Rᵀ,
    /// and the difference is left to the explicit part.
    pub fn held_velocity_jacobian(&self, j: usize) -> Option<[[f64; 2]; 2]> {
        self.held[j].valid.then_some(self.held[j].b)
    }

    /// The held film force of bearing j at journal velocity v.
    #[inline]
    pub fn force(&self, j: usize, x: [f64; 2], v: [f64; 2]) -> FilmForce {
        let h = &self.held[j];
        let e = planar_norm(x[0], x[1]);
        let (c, s) = h.turn_to(x, e);
        // Rᵀ v − v₀, the held film's F₀ + B (…), turned back by R.
        let dv = [c * v[0] + s * v[1] - h.v[0], -s * v[0] + c * v[1] - h.v[1]];
        let gx = h.f0[0] + h.b[0][0] * dv[0] + h.b[0][1] * dv[1];
        let gy = h.f0[1] + h.b[1][0] * dv[0] + h.b[1][1] * dv[1];
        let (fx, fy) = (c * gx - s * gy, s * gx + c * gy);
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

    /// The held FE film carried round a circular whirl: a quarter turn later, at the same |e| and
    /// the same velocity seen from the journal, it is not due and gives the fresh film's force at
    /// the new attitude (the mesh turns with the journal, so to round-off); a change of |e| makes
    /// it due.
    #[test]
    fn held_fe_film_turns_with_the_journal() {
        use crate::model::sfd_fe::{FeSfd, Mesh, SfdGeometry};
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let fe = || FeSfd::new(geom, Mesh::default(), 0.0).unwrap();
        let mut films = FeFilms::new([fe(), fe()], 1.0e-3, 0.01 * c, 0.3, 1e-6);
        let (e, w, mu) = (0.5 * c, -2.0 * PI * 52.0, 0.0305);
        let at = |phi: f64| {
            let x = [e * phi.cos(), e * phi.sin()];
            (x, [-w * x[1], w * x[0]])
        };
        let (x0, v0) = at(0.4);
        films.refresh(0, 0.0, x0, v0, mu);
        let (x1, v1) = at(0.4 + std::f64::consts::FRAC_PI_2);
        assert!(!films.due(0, 1e-5, x1, v1), "a turn at constant |e| needs no solve");
        let held = films.force(0, x1, v1);
        let fresh = fe().force_fresh(x1[0], x1[1], v1[0], v1[1], mu);
        let scale = fresh.fx_n.hypot(fresh.fy_n);
        assert!(scale > 10.0, "the film must carry load: {scale} N");
        assert!((held.fx_n - fresh.fx_n).abs() < 1e-9 * scale, "{held:?} vs {fresh:?}");
        assert!((held.fy_n - fresh.fy_n).abs() < 1e-9 * scale, "{held:?} vs {fresh:?}");
        // Not carried, the held force would point a quarter turn away.
        let f0 = fe().force_fresh(x0[0], x0[1], v0[0], v0[1], mu);
        assert!((f0.fx_n - fresh.fx_n).hypot(f0.fy_n - fresh.fy_n) > scale);
        let outward = [x1[0] * 1.03, x1[1] * 1.03];
        assert!(films.due(0, 1e-5, outward, v1), "|e| moved by 1.5% of c");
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
