//! The linearly implicit Rosenbrock-W step ROS34PW2 on the system's stiff block: the block's
//! Jacobian columns by finite differences, held over steps, and the solve with W = I − γhA that
//! exploits A being nonzero in the block's columns only.

use super::tableau::{RW_ALPHA, RW_B, RW_BHAT, RW_GAMMA, RW_GAMMA_OFF};
use super::{BlockDim, HybridSystem, Integrator, StiffCoordinate};

/// The block Jacobian of [`Method::RosenbrockW`] and its factorised iteration matrix.
pub(super) struct StiffBlockState<const N: usize, const B: usize>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    pub(super) coords: [StiffCoordinate; B],
    /// ∂fₙ/∂(position_c) and ∂fₙ/∂(rate_c): row n, column c.
    pub(super) row_q: [[f64; B]; N],
    pub(super) row_v: [[f64; B]; N],
    /// Rows outside the block with a nonzero entry in some column, and how many.
    pub(super) rows: [usize; N],
    pub(super) n_rows: usize,
    pub(super) in_block: [bool; N],
    /// The block's own rows of the rate equations: ∂(acceleration_r)/∂(position_c), ∂/∂(rate_c).
    pub(super) aq: nalgebra::SMatrix<f64, B, B>,
    pub(super) av: nalgebra::SMatrix<f64, B, B>,
    pub(super) valid: bool,
    /// Accepted steps since the Jacobian was evaluated.
    pub(super) age: u32,
    /// LU of I − γh·A_v − (γh)²·A_q for the step size `lu_h`.
    pub(super) lu: Option<nalgebra::LU<f64, nalgebra::Const<B>, nalgebra::Const<B>>>,
    pub(super) lu_h: f64,
}

#[inline]
fn dot_b<const B: usize>(a: &[f64; B], b: &[f64; B]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<const N: usize, const E: usize, M: Copy + PartialEq + std::fmt::Debug, const B: usize>
    Integrator<N, E, M, B>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    /// The block's Jacobian columns at (t, y) by forward differences against k1 = f(t, y).
    pub(super) fn block_jacobian<S: HybridSystem<N, E, Modes = M>>(
        &mut self,
        sys: &mut S,
        b: &mut StiffBlockState<N, B>,
    ) {
        for c in 0..B {
            for rate in [false, true] {
                let i = if rate { b.coords[c].rate } else { b.coords[c].position };
                self.ytmp = self.y;
                self.ytmp[i] = self.y[i] + 1e-7 * self.y[i].abs().max(1e3 * self.atol[i]);
                let delta = self.ytmp[i] - self.y[i];
                sys.rhs(self.t, &self.ytmp, &self.modes, &mut self.k7);
                self.stats.rhs_evaluations += 1;
                let rows = if rate { &mut b.row_v } else { &mut b.row_q };
                for n in 0..N {
                    rows[n][c] = (self.k7[n] - self.k1[n]) / delta;
                }
            }
        }
        for r in 0..B {
            let ri = b.coords[r].rate;
            for c in 0..B {
                b.aq[(r, c)] = b.row_q[ri][c];
                b.av[(r, c)] = b.row_v[ri][c];
            }
        }
        b.n_rows = 0;
        for n in 0..N {
            if !b.in_block[n] && (0..B).any(|c| b.row_q[n][c] != 0.0 || b.row_v[n][c] != 0.0) {
                b.rows[b.n_rows] = n;
                b.n_rows += 1;
            }
        }
        self.stats.jacobians += 1;
        b.valid = true;
        b.age = 0;
        b.lu = None;
    }

    /// Solves W k = r + h A u in place, where `k` holds r and (hu_q, hu_v) is h·u on the block
    /// (W = I − γh·A, A nonzero in the block's columns only): the block by its reduced B × B
    /// system, then the other rows by substitution, both terms of A in one pass over them.
    /// False if W is singular.
    fn solve_w(
        b: &StiffBlockState<N, B>,
        gh: f64,
        k: &mut [f64; N],
        hu_q: &[f64; B],
        hu_v: &[f64; B],
    ) -> bool {
        let mut r_q = nalgebra::SVector::<f64, B>::zeros();
        let mut kv = nalgebra::SVector::<f64, B>::zeros();
        for c in 0..B {
            let ri = b.coords[c].rate;
            r_q[c] = k[b.coords[c].position] + hu_v[c];
            kv[c] = k[ri] + dot_b(&b.row_q[ri], hu_q) + dot_b(&b.row_v[ri], hu_v);
        }
        // Positions' rows are d(q)/dt = v exactly, so k_q = r_q + γh k_v, and
        // (I − γh A_v − (γh)² A_q) k_v = r_v + γh A_q r_q.
        kv += b.aq * r_q * gh;
        if !b.lu.as_ref().is_some_and(|lu| lu.solve_mut(&mut kv)) {
            return false;
        }
        let (mut w_q, mut w_v) = ([0.0; B], [0.0; B]);
        for c in 0..B {
            let kq = r_q[c] + gh * kv[c];
            k[b.coords[c].rate] = kv[c];
            k[b.coords[c].position] = kq;
            w_q[c] = hu_q[c] + gh * kq;
            w_v[c] = hu_v[c] + gh * kv[c];
        }
        for &n in &b.rows[..b.n_rows] {
            k[n] += dot_b(&b.row_q[n], &w_q) + dot_b(&b.row_v[n], &w_v);
        }
        true
    }

    /// One ROS34PW2 step. The stage increments K₁..K₄ live in `rk`, k6 holds each stage's
    /// derivative.
    pub(super) fn try_step_rosenbrock<S: HybridSystem<N, E, Modes = M>>(
        &mut self,
        sys: &mut S,
        h: f64,
        b: &mut StiffBlockState<N, B>,
    ) -> f64 {
        if !b.valid {
            self.block_jacobian(sys, b);
        }
        let gh = RW_GAMMA * h;
        if b.lu.is_none() || b.lu_h != h {
            let w = nalgebra::SMatrix::<f64, B, B>::identity() - b.av * gh - b.aq * (gh * gh);
            b.lu = Some(w.lu());
            b.lu_h = h;
        }
        let t = self.t;
        let mut u_q = [0.0; B];
        let mut u_v = [0.0; B];
        for i in 0..4 {
            // The stage's argument and derivative.
            if i == 0 {
                self.k6 = self.k1;
            } else {
                self.ytmp = self.y;
                for (j, &a) in RW_ALPHA[i].iter().enumerate().take(i) {
                    if a != 0.0 {
                        for (yt, kj) in self.ytmp.iter_mut().zip(&self.rk[j]) {
                            *yt += a * kj;
                        }
                    }
                }
                let c: f64 = RW_ALPHA[i].iter().sum();
                sys.rhs(t + c * h, &self.ytmp, &self.modes, &mut self.k6);
                self.stats.rhs_evaluations += 1;
            }
            // K_i = W⁻¹ (h f + h A u) with u = Σ_j γ_ij K_j (A has the block's columns only).
            let (rk, k6) = (&mut self.rk, &self.k6);
            for c in 0..B {
                let (pq, pv) = (b.coords[c].position, b.coords[c].rate);
                let (mut q, mut v) = (0.0, 0.0);
                for (j, &g) in RW_GAMMA_OFF[i].iter().enumerate().take(i) {
                    q += g * rk[j][pq];
                    v += g * rk[j][pv];
                }
                u_q[c] = h * q;
                u_v[c] = h * v;
            }
            let k = &mut rk[i];
            for (kn, fn_) in k.iter_mut().zip(k6) {
                *kn = h * fn_;
            }
            if !Self::solve_w(b, gh, k, &u_q, &u_v) {
                return f64::INFINITY;
            }
        }
        // The error estimate, filtered through W⁻¹ on the block (as RADAU5 does, Hairer &
        // Wanner IV.8): the embedded solution is not L-stable (|R̂(∞)| ≈ 0.48), so unfiltered it
        // would count a race mode the main solution has already damped as error.
        let mut err_v = [0.0; N];
        for n in 0..N {
            let (mut y1, mut e) = (self.y[n], 0.0);
            for i in 0..4 {
                let k = self.rk[i][n];
                y1 += RW_B[i] * k;
                e += (RW_B[i] - RW_BHAT[i]) * k;
            }
            self.ynew[n] = y1;
            err_v[n] = e;
        }
        if !Self::solve_w(b, gh, &mut err_v, &[0.0; B], &[0.0; B]) {
            return f64::INFINITY;
        }
        let err = self.error_norm(|n| err_v[n]);
        if !self.accepts(err) {
            return err;
        }
        sys.rhs(t + h, &self.ynew, &self.modes, &mut self.k7);
        self.stats.rhs_evaluations += 1;
        self.hermite_dense_output(h);
        err
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{tol, Falling, NoModes};
    use super::super::{HybridSystem, Integrator, Method, StiffCoordinate, Tolerances};

    /// A light, stiffly sprung and damped mass (x₂) on a heavy, softly sprung one (x₁), which a
    /// third mass (x₀) pulls through a soft spring: modes at ≈ 0.6 and 1.6 rad/s and ≈ −1e4
    /// rad/s. State [x₀, x₁, x₂, v₀, v₁, v₂]; the stiff block is x₁ and x₂ (every coordinate the
    /// stiff spring acts on), x₀ stays explicit.
    struct StiffChain;
    const M2: f64 = 1e-4;
    const K2: f64 = 1e4;
    const C2_DAMP: f64 = 2.0;
    impl HybridSystem<6, 1> for StiffChain {
        type Modes = NoModes;
        fn rhs(&mut self, _t: f64, y: &[f64; 6], _m: &NoModes, dy: &mut [f64; 6]) {
            let f2 = -K2 * (y[2] - y[1]) - C2_DAMP * (y[5] - y[4]);
            let f0 = -(y[0] - y[1]);
            dy[0] = y[3];
            dy[1] = y[4];
            dy[2] = y[5];
            dy[3] = f0;
            dy[4] = -y[1] - f0 - f2;
            dy[5] = f2 / M2;
        }
        fn event_values(&self, _m: &NoModes, _g: &mut [f64; 1]) {}
        fn handle_event(&mut self, _t: f64, _y: &[f64; 6], _m: &mut NoModes, _w: usize) {}
        fn absolute_tolerance(&self, _tol: &Tolerances, a: &mut [f64; 6]) {
            *a = [1e-9; 6];
        }
        fn stiff_block(&self, block: &mut [StiffCoordinate]) -> bool {
            block[0] = StiffCoordinate { position: 1, rate: 4 };
            block[1] = StiffCoordinate { position: 2, rate: 5 };
            true
        }
    }

    fn stiff_chain_exact(t: f64, y0: [f64; 6]) -> nalgebra::Vector6<f64> {
        let mut a = nalgebra::Matrix6::<f64>::zeros();
        for i in 0..3 {
            a[(i, i + 3)] = 1.0;
        }
        // Rows of the accelerations, from the forces of `StiffChain::rhs`.
        a[(3, 0)] = -1.0;
        a[(3, 1)] = 1.0;
        a[(4, 0)] = 1.0;
        a[(4, 1)] = -2.0 - K2;
        a[(4, 2)] = K2;
        a[(4, 4)] = -C2_DAMP;
        a[(4, 5)] = C2_DAMP;
        a[(5, 1)] = K2 / M2;
        a[(5, 2)] = -K2 / M2;
        a[(5, 4)] = C2_DAMP / M2;
        a[(5, 5)] = -C2_DAMP / M2;
        (a * t).exp() * nalgebra::Vector6::from(y0)
    }

    #[test]
    fn rosenbrock_matches_the_exact_stiff_solution_in_far_fewer_steps_than_dopri() {
        let y0 = [0.0, 1.0, 0.5, 0.0, 0.0, 0.0];
        let run = |method| {
            let tol = Tolerances {
                rtol: 1e-6,
                min_step_s: 1e-12,
                max_step_s: 1.0,
                max_events_per_instant: 10,
                method,
                jacobian_max_age: 1000,
                fixed_step_s: 0.0,
                ..tol()
            };
            let mut s = StiffChain;
            let mut it: Integrator<6, 1, NoModes, 2> = Integrator::new(&mut s, 0.0, y0, NoModes, tol, 1e-6);
            assert_eq!(it.method(), method);
            let mut worst = 0.0_f64;
            for k in 1..=10 {
                let t = k as f64;
                it.advance_to(&mut s, t, |_, _| {}).unwrap();
                let exact = stiff_chain_exact(t, y0);
                for i in 0..3 {
                    worst = worst.max((it.y[i] - exact[i]).abs());
                }
            }
            (worst, it.stats)
        };
        let (err_rw, st_rw) = run(Method::RosenbrockW);
        let (err_dp, st_dp) = run(Method::DormandPrince5);
        // Both converge to the matrix-exponential solution at the tolerance's level.
        assert!(err_rw < 2e-5, "Rosenbrock-W position error {err_rw:e}");
        assert!(err_dp < 2e-5, "Dormand–Prince position error {err_dp:e}");
        // The explicit method is held at |hλ| ≲ 3.3 by the 1e4 rad/s mode (≥ 3,000 steps for
        // 10 s); the linearly implicit one follows the slow mode only.
        assert!(st_dp.accepted_steps > 3000, "{st_dp:?}");
        assert!(st_rw.accepted_steps * 10 < st_dp.accepted_steps, "RW {st_rw:?} vs DP {st_dp:?}");
        // The Jacobian was held: far fewer evaluations than steps.
        assert!(st_rw.jacobians * 5 < st_rw.accepted_steps, "{st_rw:?}");
    }

    #[test]
    fn rosenbrock_locates_events_on_its_dense_output_and_a_blockless_system_falls_back() {
        struct FallingBlock(Falling);
        impl HybridSystem<2, 1> for FallingBlock {
            type Modes = bool;
            fn rhs(&mut self, t: f64, y: &[f64; 2], m: &bool, dy: &mut [f64; 2]) {
                self.0.rhs(t, y, m, dy)
            }
            fn event_values(&self, m: &bool, g: &mut [f64; 1]) {
                self.0.event_values(m, g)
            }
            fn handle_event(&mut self, t: f64, y: &[f64; 2], m: &mut bool, w: usize) {
                self.0.handle_event(t, y, m, w)
            }
            fn absolute_tolerance(&self, tol: &Tolerances, a: &mut [f64; 2]) {
                self.0.absolute_tolerance(tol, a)
            }
            fn stiff_block(&self, block: &mut [StiffCoordinate]) -> bool {
                block[0] = StiffCoordinate { position: 0, rate: 1 };
                true
            }
        }
        let tol = Tolerances {
            rtol: 1e-8,
            min_step_s: 1e-12,
            max_step_s: 0.5,
            max_events_per_instant: 10,
            method: Method::RosenbrockW,
            jacobian_max_age: 8,
            fixed_step_s: 0.0,
            ..tol()
        };
        let mut s = FallingBlock(Falling { last: [0.0; 2], state_only: false });
        let mut it: Integrator<2, 1, bool, 1> = Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
        assert_eq!(it.method(), Method::RosenbrockW);
        let mut event_t = None;
        it.advance_to(&mut s, 5.0, |v, sys: &mut FallingBlock| {
            if event_t.is_none() && sys.0.last[0] <= 0.0 {
                event_t = Some(v.t_end);
            }
        })
        .unwrap();
        assert!(it.modes);
        // y = 2 − t²/2: the cubic Hermite interpolant is exact for it.
        let te = event_t.unwrap();
        assert!((te - 2.0).abs() < 1e-9, "event at {te}");
        assert!((it.y[0] - (2.0 - 12.5)).abs() < 1e-9);
        // Asking for Rosenbrock-W without a declared block integrates explicitly.
        let mut f = Falling { last: [0.0; 2], state_only: false };
        let it: Integrator<2, 1, bool, 1> = Integrator::new(&mut f, 0.0, [2.0, 0.0], false, tol, 0.1);
        assert_eq!(it.method(), Method::DormandPrince5);
    }
}
