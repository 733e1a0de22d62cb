//! The explicit embedded Runge–Kutta steps: Kutta–Merson 4(3) with a cubic Hermite dense
//! output, and Dormand–Prince 5(4) with its own 4th-order one.

use super::tableau::{
    A21, A31, A32, A41, A42, A43, A51, A52, A53, A54, A61, A62, A63, A64, A65, A71, A73, A74, A75, A76, C2,
    C3, C4, C5, D1, D3, D4, D5, D6, D7, E1, E3, E4, E5, E6, E7,
};
use super::{BlockDim, HybridSystem, Integrator};

impl<const N: usize, const E: usize, M: Copy + PartialEq + std::fmt::Debug, const B: usize>
    Integrator<N, E, M, B>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    /// Kutta–Merson 4(3) (Merson 1957; Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4):
    /// c = (0, 1/3, 1/3, 1/2, 1); y₁ = y + h (k₁ + 4k₄ + k₅)/6; the error estimate is
    /// h (2k₁ − 9k₃ + 8k₄ − k₅)/30, one fifth of the difference to the order-3 solution
    /// y + h (k₁ − 3k₃ + 4k₄)/2 (the argument of k₅). Stability function
    /// 1 + z + z²/2 + z³/6 + z⁴/24 + z⁵/144. Stages k₂…k₅ here, plus k₇ = f(t + h, y₁) for the
    /// events and the dense output, which an accepted step hands on as the next k₁: five
    /// evaluations per accepted step, four per rejected one (k₇ only once the step is accepted).
    pub(super) fn try_step_merson<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        let t = self.t;
        let y = &self.y;
        let m = self.modes;
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (1.0 / 3.0) * self.k1[i];
        }
        sys.rhs(t + h / 3.0, &self.ytmp, &m, &mut self.k2);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (1.0 / 6.0) * (self.k1[i] + self.k2[i]);
        }
        sys.rhs(t + h / 3.0, &self.ytmp, &m, &mut self.k3);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (0.125 * self.k1[i] + 0.375 * self.k3[i]);
        }
        sys.rhs(t + 0.5 * h, &self.ytmp, &m, &mut self.k4);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (0.5 * self.k1[i] - 1.5 * self.k3[i] + 2.0 * self.k4[i]);
        }
        sys.rhs(t + h, &self.ytmp, &m, &mut self.k5);
        for i in 0..N {
            self.ynew[i] = y[i] + h * (1.0 / 6.0) * (self.k1[i] + 4.0 * self.k4[i] + self.k5[i]);
        }
        self.stats.rhs_evaluations += 4;
        let err = self.error_norm(|i| {
            h * (1.0 / 30.0) * (2.0 * self.k1[i] - 9.0 * self.k3[i] + 8.0 * self.k4[i] - self.k5[i])
        });
        // The estimate needs no k₇: a rejected step is left after four evaluations.
        if self.accepts(err) {
            sys.rhs(t + h, &self.ynew, &m, &mut self.k7);
            self.stats.rhs_evaluations += 1;
            self.hermite_dense_output(h);
        }
        err
    }

    /// One Dormand–Prince trial step; fills ynew, k2..k7 and the dense output.
    pub(super) fn try_step_dopri<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        let t = self.t;
        let y = &self.y;
        let m = self.modes;
        for i in 0..N {
            self.ytmp[i] = y[i] + h * A21 * self.k1[i];
        }
        sys.rhs(t + C2 * h, &self.ytmp, &m, &mut self.k2);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (A31 * self.k1[i] + A32 * self.k2[i]);
        }
        sys.rhs(t + C3 * h, &self.ytmp, &m, &mut self.k3);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (A41 * self.k1[i] + A42 * self.k2[i] + A43 * self.k3[i]);
        }
        sys.rhs(t + C4 * h, &self.ytmp, &m, &mut self.k4);
        for i in 0..N {
            self.ytmp[i] =
                y[i] + h * (A51 * self.k1[i] + A52 * self.k2[i] + A53 * self.k3[i] + A54 * self.k4[i]);
        }
        sys.rhs(t + C5 * h, &self.ytmp, &m, &mut self.k5);
        for i in 0..N {
            self.ytmp[i] = y[i]
                + h * (A61 * self.k1[i]
                    + A62 * self.k2[i]
                    + A63 * self.k3[i]
                    + A64 * self.k4[i]
                    + A65 * self.k5[i]);
        }
        sys.rhs(t + h, &self.ytmp, &m, &mut self.k6);
        for i in 0..N {
            self.ynew[i] = y[i]
                + h * (A71 * self.k1[i]
                    + A73 * self.k3[i]
                    + A74 * self.k4[i]
                    + A75 * self.k5[i]
                    + A76 * self.k6[i]);
        }
        sys.rhs(t + h, &self.ynew, &m, &mut self.k7);
        self.stats.rhs_evaluations += 6;
        let err = self.error_norm(|i| {
            h * (E1 * self.k1[i]
                + E3 * self.k3[i]
                + E4 * self.k4[i]
                + E5 * self.k5[i]
                + E6 * self.k6[i]
                + E7 * self.k7[i])
        });
        if self.accepts(err) {
            self.dense_quartic = true;
            for i in 0..N {
                let dy = self.ynew[i] - y[i];
                let bspl = h * self.k1[i] - dy;
                self.dense[0][i] = y[i];
                self.dense[1][i] = dy;
                self.dense[2][i] = bspl;
                self.dense[3][i] = dy - h * self.k7[i] - bspl;
                self.dense[4][i] = h
                    * (D1 * self.k1[i]
                        + D3 * self.k3[i]
                        + D4 * self.k4[i]
                        + D5 * self.k5[i]
                        + D6 * self.k6[i]
                        + D7 * self.k7[i]);
            }
        }
        err
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{oscillator_landing_on_targets, tol, Bouncer, NoModes};
    use super::super::{Integrator, Method, Tolerances};

    #[test]
    fn kutta_merson_converges_at_fourth_order_and_lands_on_target() {
        let tol = Tolerances { method: Method::KuttaMerson4, ..tol() };
        // Merson's estimate tracks the propagated solution's own local error (≤ rtol per step)
        // and its global error grows with the number of steps: 1.04e-8 after 2.2 periods, where
        // Dormand–Prince's more conservative estimate keeps below 1e-8.
        let it = oscillator_landing_on_targets(tol, 3e-8);
        assert_eq!(it.method(), Method::KuttaMerson4);
        // Five evaluations per accepted step (k₁ is handed on from the previous step's end), four
        // per rejected one (no k₇), one to start.
        let st = it.stats;
        assert_eq!(st.rhs_evaluations, 5 * st.accepted_steps + 4 * st.rejected_steps + 1, "{st:?}");
        // Local error O(h⁵): halving the step divides one step's error by ≈ 32.
        let local = |h: f64| {
            let mut s = Bouncer { bounces: 0 };
            let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, h);
            it.try_step(&mut s, h);
            (it.ynew[0] - h.cos()).hypot(it.ynew[1] + h.sin())
        };
        let ratio = local(0.2) / local(0.1);
        assert!((28.0..36.0).contains(&ratio), "error ratio {ratio}");
    }

    /// The reason for the method: on an undamped oscillator at h ω = 3, one Dormand–Prince step
    /// amplifies by |R(3i)| = 1.439 while Kutta–Merson's damps (|R(3i)| = 0.225), as their
    /// stability polynomials give.
    #[test]
    fn kutta_merson_is_stable_on_the_imaginary_axis_where_dormand_prince_is_not() {
        let amplification = |method| {
            let tol = Tolerances { method, max_step_s: 10.0, ..tol() };
            let mut s = Bouncer { bounces: 0 };
            let mut it: Integrator<2, 1, NoModes> =
                Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 3.0);
            it.try_step(&mut s, 3.0);
            it.ynew[0].hypot(it.ynew[1])
        };
        let poly = |c: &[f64]| {
            // |Σ cₖ (3i)ᵏ|
            let (mut re, mut im, mut pr, mut pi) = (0.0, 0.0, 1.0, 0.0);
            for &ck in c {
                re += ck * pr;
                im += ck * pi;
                (pr, pi) = (-3.0 * pi, 3.0 * pr);
            }
            f64::hypot(re, im)
        };
        let km = amplification(Method::KuttaMerson4);
        let dp = amplification(Method::DormandPrince5);
        let r_km = poly(&[1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 144.0]);
        let r_dp = poly(&[1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 600.0]);
        assert!((km - r_km).abs() < 1e-12 && km < 1.0, "Kutta–Merson {km} vs {r_km}");
        assert!((dp - r_dp).abs() < 1e-12 && dp > 1.4, "Dormand–Prince {dp} vs {r_dp}");
    }
}
