//! One ball's quasi-static equilibrium (Eq. 5): the ball centre between its two Hertzian
//! contacts under centrifugal force, with load- and speed-dependent contact angles, solved by
//! damped Newton (continuation in the centrifugal force as a fallback), and the ball's race force
//! differentiated implicitly.

use super::{BallBearing, BallSolution, BallState, BearingError, SolveFail};
use nalgebra::{Matrix2, Vector2};

const BALL_MAX_ITER: usize = 80;

/// Everything the ball Newton needs at one iterate.
struct BallEval {
    g: Vector2<f64>,
    g_y: Matrix2<f64>,
    g_u: Matrix2<f64>,
    j_inner: Matrix2<f64>,
    q_inner: f64,
    q_outer: f64,
    delta_inner: f64,
    delta_outer: f64,
    alpha_inner: f64,
    alpha_outer: f64,
    fc: f64,
    orbit: f64,
    v: Vector2<f64>,
}

/// Hertz force f(w) = K (|w| - r0)^1.5 w/|w| and its Jacobian (zero when open).
fn contact_force(w: &Vector2<f64>, r0: f64, k: f64) -> (f64, f64, Matrix2<f64>) {
    let n = w.norm();
    let delta = n - r0;
    if delta <= 0.0 || n == 0.0 {
        return (0.0, delta, Matrix2::zeros());
    }
    let s = delta.sqrt();
    let q = k * delta * s;
    let dq = 1.5 * k * s;
    let u = w / n;
    let uu = u * u.transpose();
    let j = uu * dq + (Matrix2::identity() - uu) * (q / n);
    (q, delta, j)
}

impl BallBearing {
    /// Orbit-speed ratio w_c/w_i (outer-raceway control) and its partials in a_i, a_o.
    fn orbit_ratio(&self, ai: f64, ao: f64) -> (f64, f64, f64) {
        let num = 1.0 - self.gamma * ai.cos();
        let den = 1.0 + (ai - ao).cos();
        let s = (ai - ao).sin();
        let h = num / den;
        let h_ai = (self.gamma * ai.sin() * den + num * s) / (den * den);
        let h_ao = -num * s / (den * den);
        (h, h_ai, h_ao)
    }

    /// Groove-centre separation vector (axial, radial) for local displacements.
    fn groove_separation(&self, ua: f64, ur: f64) -> Vector2<f64> {
        Vector2::new(self.a_free * self.alpha0.sin() + ua, self.a_free * self.alpha0.cos() + ur)
    }

    /// Residual of Eq. (5) and its derivatives at ball centre `y` (from the outer groove
    /// centre); `None` if a contact is open (the two-contact branch needs both closed).
    /// `lambda` scales F_c (1 for the real problem; below 1 only on the continuation path).
    fn ball_eval(&self, y: &Vector2<f64>, sep: &Vector2<f64>, w: f64, lambda: f64) -> Option<BallEval> {
        let v = sep - y;
        let (qi, di, ji) = contact_force(&v, self.r_inner, self.k_inner);
        let (qo, d_o, jo) = contact_force(y, self.r_outer, self.k_outer);
        if di <= 0.0 || d_o <= 0.0 {
            return None;
        }
        let ai = v[0].atan2(v[1]);
        let ao = y[0].atan2(y[1]);
        let (h, h_ai, h_ao) = self.orbit_ratio(ai, ao);
        let w2 = w * w;
        let fc = lambda * self.centrifugal_coeff * w2 * h * h;
        // dF_c/dv and dF_c/dy through the contact angles (atan2 derivatives).
        let vn2 = v.norm_squared();
        let yn2 = y.norm_squared();
        let dfc = lambda * 2.0 * self.centrifugal_coeff * w2 * h;
        let c_v = Vector2::new(v[1], -v[0]) * (dfc * h_ai / vn2);
        let c_y = Vector2::new(y[1], -y[0]) * (dfc * h_ao / yn2);
        let g = v * (qi / v.norm()) - y * (qo / y.norm()) + Vector2::new(0.0, fc);
        let mut g_y = -ji - jo;
        let mut g_u = ji;
        // F_c acts radially: only the radial row picks up its derivatives.
        for c in 0..2 {
            g_y[(1, c)] += c_y[c] - c_v[c];
            g_u[(1, c)] += c_v[c];
        }
        Some(BallEval {
            g,
            g_y,
            g_u,
            j_inner: ji,
            q_inner: qi,
            q_outer: qo,
            delta_inner: di,
            delta_outer: d_o,
            alpha_inner: ai,
            alpha_outer: ao,
            fc,
            orbit: w * h,
            v,
        })
    }

    /// Solves Eq. (5) for one ball whose inner groove centre is displaced by `axial_m`
    /// (along the bearing's loading direction) and `radial_m` (outward) from the free
    /// position, at inner-race speed `speed_rad_s`.
    pub fn solve_ball(
        &self,
        axial_m: f64,
        radial_m: f64,
        speed_rad_s: f64,
    ) -> Result<BallSolution, BearingError> {
        if !(axial_m.is_finite() && radial_m.is_finite() && speed_rad_s.is_finite()) {
            return Err(BearingError::InvalidInput {
                what: "solve_ball",
                reason: "displacements and speed must be finite",
            });
        }
        self.ball(axial_m, radial_m, speed_rad_s, None)
            .map(|(s, _)| s)
            .map_err(|f| f.into_error(0.0, speed_rad_s))
    }

    /// Per-ball solve. Returns the solution and the ball-centre position for warm starts.
    pub(super) fn ball(
        &self,
        ua: f64,
        ur: f64,
        w: f64,
        warm: Option<Vector2<f64>>,
    ) -> Result<(BallSolution, Vector2<f64>), SolveFail> {
        let sep = self.groove_separation(ua, ur);
        let sep_n = sep.norm();
        let ri = self.r_inner;
        let ro = self.r_outer;
        let (h0, _, _) = self.orbit_ratio(self.alpha0, self.alpha0);
        let fc_nominal = self.centrifugal_coeff * w * w * h0 * h0;

        // Ball thrown onto the bottom of the outer groove (a_o = 0) by F_c alone. F_c is taken
        // with the same angle-dependent orbit speed as in the two-contact branch, so that the
        // two branches meet continuously where the inner contact opens (a short fixed point:
        // F_c depends on a_i only through the cage speed).
        let mut fc_star = fc_nominal;
        let mut y_star = Vector2::new(0.0, ro);
        for _ in 0..50 {
            y_star = Vector2::new(0.0, ro + (fc_star / self.k_outer).powf(2.0 / 3.0));
            let v = sep - y_star;
            let (h, _, _) = self.orbit_ratio(v[0].atan2(v[1]), 0.0);
            let next = self.centrifugal_coeff * w * w * h * h;
            let done = (next - fc_star).abs() <= 1e-15 * next;
            fc_star = next;
            if done {
                break;
            }
        }
        // Branches with no inner contact: the race force and its derivative are zero.
        let open = |y: Vector2<f64>, fc: f64, qo: f64, d_o: f64| {
            let v = sep - y;
            let (h, _, _) = self.orbit_ratio(v[0].atan2(v[1]), y[0].atan2(y[1]));
            let sol = BallSolution {
                state: BallState {
                    azimuth_rad: 0.0,
                    inner_load_n: 0.0,
                    outer_load_n: qo,
                    inner_contact_angle_deg: v[0].atan2(v[1]).to_degrees(),
                    outer_contact_angle_deg: y[0].atan2(y[1]).to_degrees(),
                    inner_deflection_m: v.norm() - ri,
                    outer_deflection_m: d_o,
                    centrifugal_force_n: fc,
                    orbit_speed_rad_s: w * h,
                    centre_axial_m: y[0],
                    centre_radial_m: y[1],
                },
                race_force_n: [0.0, 0.0],
                race_force_jacobian_n_per_m: [[0.0; 2]; 2],
                iterations: 0,
            };
            (sol, y)
        };
        if w == 0.0 {
            // At rest a ball with room to float carries nothing (its position is arbitrary;
            // report it on the groove-centre line touching the outer race).
            if sep_n <= ri + ro {
                return Ok(open(sep * (ro / sep_n.max(f64::MIN_POSITIVE)), 0.0, 0.0, 0.0));
            }
        } else if (sep - y_star).norm() <= ri {
            // The inner race does not reach the thrown-out ball: it skids on the outer race
            // (the reported cage speed then only follows the rolling formula nominally).
            let d_o = y_star[1] - ro;
            return Ok(open(y_star, fc_star, fc_star, d_o));
        }

        // Two-contact branch: pick the best valid starting point.
        let mut candidates: [Option<Vector2<f64>>; 3] = [warm, None, None];
        let overlap = sep_n - ri - ro;
        if overlap > 0.0 {
            // Split the overlap as Q_i = Q_o would (no F_c), on the groove-centre line.
            let ratio = (self.k_outer / self.k_inner).powf(2.0 / 3.0);
            let d_o = overlap / (1.0 + ratio);
            candidates[1] = Some(sep * ((ro + d_o) / sep_n));
        }
        if w != 0.0 {
            candidates[2] = Some(y_star);
        }
        let mut best: Option<(Vector2<f64>, BallEval)> = None;
        for y in candidates.into_iter().flatten() {
            if let Some(ev) = self.ball_eval(&y, &sep, w, 1.0) {
                let better = match &best {
                    None => true,
                    Some((_, b)) => ev.g.norm() < b.g.norm(),
                };
                if better {
                    best = Some((y, ev));
                }
            }
        }
        let direct = match best {
            Some((y, ev)) => self.ball_newton(y, ev, &sep, w, 1.0),
            None => Err(SolveFail { iterations: 0, residual: f64::NAN }),
        };
        let (y, ev, iterations) = match direct {
            Ok(r) => r,
            // Near the free geometry at speed F_c dwarfs the stiffness of barely closed
            // contacts and Newton can wander; fall back to continuation in F_c from the
            // rest solution (collinear, exact), which needs a closed rest overlap.
            Err(fail) if overlap > 0.0 && w != 0.0 => {
                let ratio = (self.k_outer / self.k_inner).powf(2.0 / 3.0);
                let mut y = sep * ((ro + overlap / (1.0 + ratio)) / sep_n);
                let mut lambda: f64 = 0.0;
                let mut dl = 0.25;
                let mut total = 0;
                let mut result = None;
                while dl > 1e-6 && total < 20 * BALL_MAX_ITER {
                    let next = (lambda + dl).min(1.0);
                    let attempt = self
                        .ball_eval(&y, &sep, w, next)
                        .ok_or(fail)
                        .and_then(|ev| self.ball_newton(y, ev, &sep, w, next));
                    match attempt {
                        Ok((y_new, ev_new, it)) => {
                            total += it;
                            y = y_new;
                            lambda = next;
                            if lambda >= 1.0 {
                                result = Some((y_new, ev_new, total));
                                break;
                            }
                            dl *= 2.0;
                        }
                        Err(f) => {
                            total += f.iterations;
                            dl *= 0.5;
                        }
                    }
                }
                result.ok_or(SolveFail { iterations: total, residual: fail.residual })?
            }
            Err(fail) => return Err(fail),
        };

        // Implicit differentiation: dy/du = -g_y^-1 g_u, dq/du = -J_i (I - dy/du).
        let Some(inv) = ev.g_y.try_inverse() else {
            return Err(SolveFail { iterations, residual: ev.g.norm() });
        };
        let dy_du = -(inv * ev.g_u);
        let dq_du = -(ev.j_inner * (Matrix2::identity() - dy_du));
        let q = -(ev.v * (ev.q_inner / ev.v.norm()));
        let sol = BallSolution {
            state: BallState {
                azimuth_rad: 0.0,
                inner_load_n: ev.q_inner,
                outer_load_n: ev.q_outer,
                inner_contact_angle_deg: ev.alpha_inner.to_degrees(),
                outer_contact_angle_deg: ev.alpha_outer.to_degrees(),
                inner_deflection_m: ev.delta_inner,
                outer_deflection_m: ev.delta_outer,
                centrifugal_force_n: ev.fc,
                orbit_speed_rad_s: ev.orbit,
                centre_axial_m: y[0],
                centre_radial_m: y[1],
            },
            race_force_n: [q[0], q[1]],
            race_force_jacobian_n_per_m: [[dq_du[(0, 0)], dq_du[(0, 1)]], [dq_du[(1, 0)], dq_du[(1, 1)]]],
            iterations,
        };
        Ok((sol, y))
    }

    /// Damped Newton on Eq. (5) for one ball from `y` (whose evaluation is `ev`).
    fn ball_newton(
        &self,
        mut y: Vector2<f64>,
        mut ev: BallEval,
        sep: &Vector2<f64>,
        w: f64,
        lambda: f64,
    ) -> Result<(Vector2<f64>, BallEval, usize), SolveFail> {
        let mut iterations = 0;
        while iterations < BALL_MAX_ITER {
            let scale = ev.q_inner.max(ev.q_outer).max(ev.fc).max(1e-12);
            let norm = ev.g.norm();
            if norm <= 1e-13 * scale {
                return Ok((y, ev, iterations));
            }
            let fail = SolveFail { iterations, residual: norm };
            let Some(inv) = ev.g_y.try_inverse() else {
                return Err(fail);
            };
            let step = -(inv * ev.g);
            iterations += 1;
            // Backtrack to keep both contacts closed and the imbalance falling.
            let mut t = 1.0;
            let mut accepted = None;
            for _ in 0..60 {
                let y_new = y + step * t;
                // (No let-chain: the module must also build under edition 2021.)
                let trial = self.ball_eval(&y_new, sep, w, lambda);
                if let Some(ev_new) = trial.filter(|e| e.g.norm() < (1.0 - 1e-4 * t) * norm) {
                    accepted = Some((y_new, ev_new));
                    break;
                }
                t *= 0.5;
            }
            let Some((y_new, ev_new)) = accepted else {
                // No decrease possible: fine if we are at round-off level already.
                return if norm <= 1e-9 * scale { Ok((y, ev, iterations)) } else { Err(fail) };
            };
            let tiny = (step * t).norm() <= 1e-15 * y.norm();
            y = y_new;
            ev = ev_new;
            if tiny {
                return Ok((y, ev, iterations));
            }
        }
        Err(SolveFail { iterations, residual: ev.g.norm() })
    }
}
