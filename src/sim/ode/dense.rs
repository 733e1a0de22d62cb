//! Dense output: the evaluation of the nested polynomial an accepted step leaves behind, and the
//! cubic Hermite one on the step's end values and derivatives that the Kutta–Merson, ARK and
//! Rosenbrock-W steps build (Dormand–Prince builds its own quartic).

use super::{BlockDim, Integrator};

#[inline]
pub(super) fn dense_eval<const N: usize>(d: &[[f64; N]; 5], theta: f64, out: &mut [f64; N]) {
    let t1 = 1.0 - theta;
    for i in 0..N {
        out[i] = d[0][i] + theta * (d[1][i] + t1 * (d[2][i] + theta * (d[3][i] + t1 * d[4][i])));
    }
}

impl<const N: usize, const E: usize, M: Copy + PartialEq + std::fmt::Debug, const B: usize>
    Integrator<N, E, M, B>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    /// Cubic Hermite dense output on (y, k₁) and (y_new, k₇), in the nested layout of
    /// `dense_eval` (its last coefficient zero).
    pub(super) fn hermite_dense_output(&mut self, h: f64) {
        for i in 0..N {
            let dy = self.ynew[i] - self.y[i];
            let d2 = h * self.k1[i] - dy;
            self.dense[0][i] = self.y[i];
            self.dense[1][i] = dy;
            self.dense[2][i] = d2;
            self.dense[3][i] = dy - h * self.k7[i] - d2;
        }
        if self.dense_quartic {
            self.dense[4] = [0.0; N];
            self.dense_quartic = false;
        }
    }

    /// The dense-output solution at fraction θ ∈ [0, 1] of the last accepted step.
    pub fn interpolate(&self, theta: f64, out: &mut [f64; N]) {
        dense_eval(&self.dense, theta, out);
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{tol, Bouncer, NoModes};
    use super::super::{Integrator, Method, Tolerances};

    #[test]
    fn dense_output_is_fourth_order_accurate() {
        let mut s = Bouncer { bounces: 0 };
        let tol = Tolerances {
            rtol: 1e-6,
            min_step_s: 1e-12,
            max_step_s: 0.2,
            max_events_per_instant: 10,
            method: Method::DormandPrince5,
            jacobian_max_age: 1,
            fixed_step_s: 0.0,
            ..tol()
        };
        let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 0.2);
        // One step of 0.2 (error well inside tolerance); check the interpolant mid-step.
        let e = it.try_step(&mut s, 0.2);
        assert!(e <= 1.0);
        let mut y = [0.0; 2];
        for &th in &[0.25, 0.5, 0.75] {
            it.interpolate(th, &mut y);
            let t: f64 = th * 0.2;
            assert!((y[0] - t.cos()).abs() < 2e-7, "θ={th}: {} vs {}", y[0], t.cos());
            assert!((y[1] + t.sin()).abs() < 2e-7);
        }
    }
}
