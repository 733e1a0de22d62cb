//! The inner race's equilibrium in five degrees of freedom (Eq. 4): the balls' summed force on
//! the race and its analytic Jacobian, which is the bearing's stiffness matrix (Eq. 6), and the
//! Newton–Raphson solve for the displacement under a load.

use super::{
    BallBearing, BallState, BearingError, BearingSolution, InnerRaceDisplacement, InnerRaceLoad, Mat5,
    SolveFail, Vec5,
};
use nalgebra::{Matrix2, SMatrix, Vector2};
use std::f64::consts::PI;

pub(super) const RACE_MAX_ITER: usize = 100;

impl BallBearing {
    /// Local ball displacements u_j = T_j X: (axial, radial).
    fn ball_transform(&self, j: usize) -> SMatrix<f64, 2, 5> {
        let (c, s) = (self.cos_psi[j], self.sin_psi[j]);
        let r = self.r_groove_inner;
        SMatrix::<f64, 2, 5>::new(0.0, 0.0, 1.0, r * s, -r * c, c, s, 0.0, 0.0, 0.0)
    }

    /// Ball force on the inner race (sum T' q) and its Jacobian (sum T' dq/du T) at X.
    fn race_force(
        &self,
        x: &Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
        mut balls: Option<&mut Vec<BallState>>,
    ) -> Result<(Vec5, Mat5, f64), SolveFail> {
        let mut f = Vec5::zeros();
        let mut jac = Mat5::zeros();
        let mut load_sum = 0.0;
        if let Some(b) = balls.as_deref_mut() {
            b.clear();
        }
        // `warm` holds one slot per ball (all callers size it so).
        for (j, slot) in warm.iter_mut().enumerate() {
            let t = self.ball_transform(j);
            let u = t * x;
            let (sol, y) = self.ball(u[0], u[1], w, *slot)?;
            *slot = Some(y);
            let q = Vector2::new(sol.race_force_n[0], sol.race_force_n[1]);
            let d = sol.race_force_jacobian_n_per_m;
            let dq = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1]);
            f += t.transpose() * q;
            jac += t.transpose() * dq * t;
            load_sum += sol.state.inner_load_n;
            if let Some(b) = balls.as_deref_mut() {
                let mut st = sol.state;
                st.azimuth_rad = 2.0 * PI * j as f64 / self.cos_psi.len() as f64;
                b.push(st);
            }
        }
        Ok((f, jac, load_sum))
    }

    pub(super) fn solution_at(
        &self,
        x: &Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
        iterations: usize,
    ) -> Result<BearingSolution, SolveFail> {
        let mut balls = Vec::with_capacity(self.cos_psi.len());
        let (f, jac, _) = self.race_force(x, w, warm, Some(&mut balls))?;
        let mut k = [[0.0; 5]; 5];
        for (r, row) in k.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = -jac[(r, c)];
            }
        }
        Ok(BearingSolution {
            speed_rad_s: w,
            displacement: InnerRaceDisplacement::from_vec(x),
            ball_force_on_inner_race: InnerRaceLoad::from_vec(&f),
            balls,
            stiffness_matrix_si: k,
            iterations,
        })
    }

    /// Ball forces, ball states and stiffness at an imposed inner-race displacement.
    pub fn evaluate(
        &self,
        displacement: InnerRaceDisplacement,
        speed_rad_s: f64,
    ) -> Result<BearingSolution, BearingError> {
        let x = displacement.to_vec();
        if !(x.iter().all(|v| v.is_finite()) && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "evaluate",
                reason: "displacement and speed must be finite",
            });
        }
        let mut warm = vec![None; self.cos_psi.len()];
        self.solution_at(&x, speed_rad_s, &mut warm, 0).map_err(|f| f.into_error(0.0, speed_rad_s))
    }

    /// Axial deflection of this bearing under pure axial load at rest with the contact angle
    /// frozen at alpha_0 (Q = F/(Z sin a0), delta_n = (Q/K_n)^(2/3), z = delta_n / sin a0):
    /// only a starting point for Newton.
    fn axial_guess(&self, fz: f64) -> f64 {
        let kn = self.series_stiffness();
        let s = self.alpha0.sin().max(0.05);
        let q = fz.abs() / (self.cos_psi.len() as f64 * s);
        (q / kn).powf(2.0 / 3.0) / s
    }

    /// Ball-to-both-races series constant K_n (N/m^1.5).
    fn series_stiffness(&self) -> f64 {
        (self.k_inner.powf(-2.0 / 3.0) + self.k_outer.powf(-2.0 / 3.0)).powf(-1.5)
    }

    /// Solves Eq. (4) for the inner-race displacement under `load` at `speed_rad_s`.
    /// A single angular-contact bearing needs a positive axial load `fz_n`.
    pub fn solve(
        &self,
        load: InnerRaceLoad,
        speed_rad_s: f64,
        initial: Option<InnerRaceDisplacement>,
    ) -> Result<BearingSolution, BearingError> {
        let fext = load.to_vec();
        if !(fext.iter().all(|v| v.is_finite()) && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "solve",
                reason: "load and speed must be finite",
            });
        }
        if load.fz_n <= 0.0 {
            return Err(BearingError::InvalidInput {
                what: "load.fz_n",
                reason: "a single angular-contact bearing needs a positive axial load",
            });
        }
        let x0 = match initial {
            Some(d) => d.to_vec(),
            None => Vec5::new(0.0, 0.0, self.axial_guess(load.fz_n), 0.0, 0.0),
        };
        let mut warm = vec![None; self.cos_psi.len()];
        self.newton(&fext, x0, speed_rad_s, &mut warm).map_err(|f| f.into_error(load.fz_n, speed_rad_s))
    }

    /// Newton–Raphson on R(X) = F + sum T' Q = 0 with the analytic Jacobian.
    fn newton(
        &self,
        fext: &Vec5,
        x0: Vec5,
        w: f64,
        warm: &mut [Option<Vector2<f64>>],
    ) -> Result<BearingSolution, SolveFail> {
        let r = self.r_groove_inner;
        // Moments are compared as forces at the groove radius.
        let scaled = |v: &Vec5| Vec5::new(v[0], v[1], v[2], v[3] / r, v[4] / r);
        let ext_scale = scaled(fext).norm();
        let mut x = x0;
        let (mut f, mut jac, mut load_sum) = self.race_force(&x, w, warm, None)?;
        let mut iterations = 0;
        loop {
            let res = scaled(&(fext + f));
            let tol = 1e-11 * ext_scale.max(load_sum / self.cos_psi.len() as f64).max(1e-9);
            let res_max = res.amax();
            if res_max <= tol {
                return self.solution_at(&x, w, warm, iterations);
            }
            if iterations >= RACE_MAX_ITER {
                return Err(SolveFail { iterations, residual: res_max });
            }
            let fail = SolveFail { iterations, residual: res_max };
            let Some(step) = jac.lu().solve(&(-(fext + f))) else {
                return Err(fail);
            };
            iterations += 1;
            // Cap the step at the free groove separation: a larger one means an unloaded
            // start and would throw the race through the balls.
            let trans = Vector2::new(step[0], step[1]).norm().max(step[2].abs());
            let rot = Vector2::new(step[3], step[4]).norm() * r;
            let mut t = (self.a_free / trans.max(rot).max(1e-300)).min(1.0);
            let norm0 = res.norm();
            let mut accepted = false;
            for _ in 0..40 {
                let x_new = x + step * t;
                if let Ok((f_new, j_new, l_new)) = self.race_force(&x_new, w, warm, None) {
                    let n_new = scaled(&(fext + f_new)).norm();
                    // A point with every inner contact open has no stiffness to go on from
                    // (and a loaded race is never in equilibrium there): shorten the step.
                    let alive = l_new > 0.0 || ext_scale == 0.0;
                    if alive && (n_new < (1.0 - 1e-4 * t) * norm0 || n_new <= tol) {
                        x = x_new;
                        f = f_new;
                        jac = j_new;
                        load_sum = l_new;
                        accepted = true;
                        break;
                    }
                }
                t *= 0.5;
            }
            if !accepted {
                return Err(fail);
            }
        }
    }
}
