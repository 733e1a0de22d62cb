//! The finite-element film of [`crate::model::sfd_fe`], tabulated: the same mesh, the same
//! cavitation, solved once over a grid at start-up and then interpolated, so that a film update
//! costs the same few hundred nanoseconds whatever the journal does. It is what a real-time rig
//! needs of the film: the direct solver's cost follows the cavitated set, which an impact turns
//! over wholesale (a re-factorisation is ≈ 45 µs, `cargo bench --bench sfd`), and a fixed-period
//! loop cannot wait for it.
//!
//! Why three coordinates are enough. With the mesh turned to the attitude, the matrix K̂ = μK/c³
//! depends on ε = |e|/c alone, and the squeeze load on the velocity's components (v_r, v_t) along
//! and across the eccentricity. Writing u = P − P_a, the film solves K̂ u = (μ/c³) (v_r g_r + v_t
//! g_t) with u ≥ −P_a (cavitation at 0 Pa absolute) and the complementarity conditions. Dividing
//! by q = μ|v|/c³: the scaled pressure u/q solves a problem in which only the velocity's direction
//! α = atan2(v_t, v_r) and the bound −P_a/q appear. So the force is
//!
//! ```text
//!     F_rt = (μ |v| / c³) · G(ε, α, λ),      λ = μ |v| R L / (P_a c³),
//! ```
//!
//! G a function of three variables, λ the squeeze pressure scale over the supply pressure. Below
//! λ ≈ 1e-3 nothing cavitates at ε ≤ 0.9 (G is then linear in (cos α, sin α)); as λ → ∞ the
//! supply pressure no longer matters and G tends to a limit. The table spans log₁₀λ from −5 to 6
//! and holds G at the ends beyond.
//!
//! Grid: ε through w = −ln(1 − ε) uniform up to the film's cutoff (steps shrink with the minimum
//! film 1 − ε, where G grows like (1 − ε)^−1.5); α uniform over the turn, built over [0, π] and
//! reflected (the mesh is symmetric about the eccentricity line, so G_r is even in α and G_t
//! odd); log₁₀λ uniform. Interpolation: four-point Lagrange in each coordinate (64 entries a
//! look-up), periodic in α, the stencil shifted inwards at the ends of ε and λ. The velocity
//! Jacobian comes from the same interpolant's derivatives, so the held linearisation of
//! [`crate::model::damper::FeFilms`] is that of the table.
//!
//! The film's power loss and cavitated fraction are not tabulated: the caller books −F·v, as it
//! does for the held direct film.

use crate::model::planar_norm;
use crate::model::sfd_fe::{frame_jacobian, FeSfd, FeSfdOptions, RefactorCriterion, SfdError, SfdGeometry};
use serde::{Deserialize, Serialize};
use std::f64::consts::{LN_10, PI, TAU};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// log₁₀λ at the table's ends.
const LOG_LAMBDA_MIN: f64 = -5.0;
const LOG_LAMBDA_MAX: f64 = 6.0;

/// The table's resolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableGrid {
    /// Points in ε, from 0 to the cutoff (uniform in −ln(1 − ε)).
    pub eccentricity_points: usize,
    /// Points over the turn of the velocity's direction (a multiple of 2: built over half a turn).
    pub direction_points: usize,
    /// Points a decade of λ, over the 11 decades 1e-5 … 1e6.
    pub ratio_points_per_decade: usize,
}

impl Default for TableGrid {
    fn default() -> Self {
        Self { eccentricity_points: 30, direction_points: 96, ratio_points_per_decade: 8 }
    }
}

impl TableGrid {
    pub fn validate(&self) -> Result<(), String> {
        if !(4..=400).contains(&self.eccentricity_points) {
            return Err(format!("eccentricity points must be in 4..=400, got {}", self.eccentricity_points));
        }
        if !(8..=720).contains(&self.direction_points) || self.direction_points % 2 != 0 {
            return Err(format!(
                "direction points must be even and in 8..=720, got {}",
                self.direction_points
            ));
        }
        if !(1..=20).contains(&self.ratio_points_per_decade) {
            return Err(format!(
                "ratio points per decade must be in 1..=20, got {}",
                self.ratio_points_per_decade
            ));
        }
        Ok(())
    }

    fn ratio_points(&self) -> usize {
        ((LOG_LAMBDA_MAX - LOG_LAMBDA_MIN) as usize) * self.ratio_points_per_decade + 1
    }
}

/// Errors from building a table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Sfd(#[from] SfdError),
    #[error("film table grid: {0}")]
    Grid(String),
    #[error("film table: the eccentricity cutoff must be in (0, 0.99], got {0}")]
    Cutoff(f64),
    #[error("film table: the FE solve did not converge at ε = {eps:.4}, direction {alpha_deg:.1}°, λ = {lambda:.3e}")]
    Unconverged { eps: f64, alpha_deg: f64, lambda: f64 },
}

/// What a table is built from; two requests with equal keys share one table.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    geom: SfdGeometry,
    opts: FeSfdOptions,
    grid: TableGrid,
    eps_max: f64,
}

/// The film force over (ε, α, log₁₀λ), normalised by μ|v|/c³ [m⁴]: radial and tangential.
#[derive(Debug)]
pub struct FilmTable {
    key: Key,
    n_w: usize,
    n_a: usize,
    n_l: usize,
    dw: f64,
    dl: f64,
    /// R L / (P_a c³) [1/(Pa s · m/s)]: λ = μ |v| · this (∞ without a supply pressure).
    lambda_per_mu_v: f64,
    /// [(iw · n_a + ia) · n_l + il] = (G_r, G_t).
    g: Vec<[f64; 2]>,
}

/// Four-point Lagrange weights and their derivatives at x ∈ [0, 3] on nodes 0, 1, 2, 3.
#[inline]
fn lagrange4(x: f64) -> ([f64; 4], [f64; 4]) {
    let d = [x, x - 1.0, x - 2.0, x - 3.0];
    const DEN: [f64; 4] = [-6.0, 2.0, -2.0, 6.0];
    let mut w = [0.0; 4];
    let mut dw = [0.0; 4];
    for k in 0..4 {
        let (mut p, mut s) = (1.0, 0.0);
        for m in 0..4 {
            if m != k {
                // Product rule: s accumulates the derivative of the running product.
                s = s * d[m] + p;
                p *= d[m];
            }
        }
        w[k] = p / DEN[k];
        dw[k] = s / DEN[k];
    }
    (w, dw)
}

/// Stencil start and local coordinate for grid coordinate g on n ≥ 4 points (not periodic).
#[inline]
fn stencil(g: f64, n: usize) -> (usize, f64) {
    let i = (g.floor().max(0.0) as usize).min(n - 2);
    let start = i.saturating_sub(1).min(n - 4);
    (start, g - start as f64)
}

/// Film tables built once and handed out again for the same damper, grid and cut-off. Whoever
/// builds many models one after another holds one (the rig keeps one for the process, so that a
/// soak campaign's rigs, built one after another, build one table); a model built alone builds
/// its own.
#[derive(Debug, Default)]
pub struct FilmTables {
    built: Mutex<Vec<Arc<FilmTable>>>,
}

impl FilmTables {
    pub const fn new() -> Self {
        Self { built: Mutex::new(Vec::new()) }
    }

    /// The table for this damper: built on the first request (in parallel over ε) and shared
    /// after. Tables are kept as long as `self` (≈ 4 MB each at the default grid).
    pub fn get(
        &self,
        geom: SfdGeometry,
        opts: FeSfdOptions,
        grid: TableGrid,
        eps_max: f64,
    ) -> Result<Arc<FilmTable>, TableError> {
        let key = Key::new(geom, opts, grid, eps_max);
        // Held while building, so that a second request waits for the first table.
        let mut built = self.built.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = built.iter().find(|t| t.key == key) {
            return Ok(Arc::clone(t));
        }
        let t = Arc::new(FilmTable::build(key)?);
        built.push(Arc::clone(&t));
        Ok(t)
    }

    /// How many tables are held.
    pub fn len(&self) -> usize {
        self.built.lock().map_or(0, |b| b.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Key {
    /// The options' refactoring settings do not matter: every grid point is solved on a matrix
    /// at its own ε.
    fn new(geom: SfdGeometry, opts: FeSfdOptions, grid: TableGrid, eps_max: f64) -> Self {
        let opts = FeSfdOptions {
            refactor_fraction: 0.0,
            refactor_criterion: RefactorCriterion::EccentricityChange,
            ..opts
        };
        Key { geom, opts, grid, eps_max }
    }
}

impl FilmTable {
    /// The table for this damper, built here (in parallel over ε), up to the film's cut-off
    /// `eps_max`. [`FilmTables`] shares one between models.
    pub fn new(
        geom: SfdGeometry,
        opts: FeSfdOptions,
        grid: TableGrid,
        eps_max: f64,
    ) -> Result<Self, TableError> {
        Self::build(Key::new(geom, opts, grid, eps_max))
    }

    fn build(key: Key) -> Result<Self, TableError> {
        let Key { geom, opts, grid, eps_max } = key;
        geom.validate()?;
        grid.validate().map_err(TableError::Grid)?;
        if !(eps_max > 0.0 && eps_max <= 0.99) {
            return Err(TableError::Cutoff(eps_max));
        }
        let (n_w, n_a, n_l) = (grid.eccentricity_points, grid.direction_points, grid.ratio_points());
        let dw = -(1.0 - eps_max).ln() / (n_w - 1) as f64;
        let dl = (LOG_LAMBDA_MAX - LOG_LAMBDA_MIN) / (n_l - 1) as f64;
        let c = geom.clearance_m;
        let c3 = c * c * c;
        let p_a = geom.supply_pressure_pa;
        let lambda_per_mu_v =
            if p_a > 0.0 { geom.radius_m * geom.length_m / (p_a * c3) } else { f64::INFINITY };
        let half = n_a / 2;
        let row_of = |iw: usize| -> Result<Vec<[f64; 2]>, TableError> {
            let mut fe = FeSfd::with_options(geom, opts)?;
            let eps = 1.0 - (-(iw as f64) * dw).exp();
            let mut row = vec![[0.0; 2]; n_a * n_l];
            // Unit viscosity: G does not depend on it.
            for ia in 0..=half {
                let alpha = TAU * ia as f64 / n_a as f64;
                let (sa, ca) = alpha.sin_cos();
                // Serpentine in λ, so that each solve starts from a neighbour's cavitated set.
                for step in 0..n_l {
                    let il = if ia % 2 == 0 { step } else { n_l - 1 - step };
                    let lambda = 10f64.powf(LOG_LAMBDA_MIN + il as f64 * dl);
                    let speed = if p_a > 0.0 { lambda / lambda_per_mu_v } else { 1.0 };
                    let before = fe.counters().unconverged_calls;
                    let f = fe.force(eps * c, 0.0, speed * ca, speed * sa, 1.0);
                    if fe.counters().unconverged_calls != before || !f.radial_n.is_finite() {
                        return Err(TableError::Unconverged { eps, alpha_deg: alpha.to_degrees(), lambda });
                    }
                    let q = speed / c3;
                    let gr = f.radial_n / q;
                    let gt = f.tangential_n / q;
                    row[ia * n_l + il] = [gr, gt];
                    // The mirror image: α → −α reflects the film about the eccentricity line.
                    if ia > 0 && ia < half {
                        row[(n_a - ia) * n_l + il] = [gr, -gt];
                    }
                }
            }
            Ok(row)
        };
        // Rows of ε shared out to scoped threads, not rayon: a caller on a rayon worker (a
        // parallel case study) would otherwise steal another case while it holds the cache's
        // lock, and that case would wait on the same lock on the same thread.
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(n_w);
        let next = AtomicUsize::new(0);
        let mut rows: Vec<Option<Result<Vec<[f64; 2]>, TableError>>> = (0..n_w).map(|_| None).collect();
        std::thread::scope(|s| {
            let workers: Vec<_> = (0..threads)
                .map(|_| {
                    s.spawn(|| {
                        let mut done = Vec::new();
                        loop {
                            let iw = next.fetch_add(1, Ordering::Relaxed);
                            if iw >= n_w {
                                break done;
                            }
                            done.push((iw, row_of(iw)));
                        }
                    })
                })
                .collect();
            for w in workers {
                // A panicking row (a bug) is re-raised here, where the build was asked for.
                for (iw, r) in w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)) {
                    rows[iw] = Some(r);
                }
            }
        });
        let mut g = Vec::with_capacity(n_w * n_a * n_l);
        for r in rows {
            g.extend(r.expect("every row is built")?);
        }
        Ok(Self { key, n_w, n_a, n_l, dw, dl, lambda_per_mu_v, g })
    }

    /// The table's grid.
    pub fn grid(&self) -> TableGrid {
        self.key.grid
    }

    /// Eccentricity ratio up to which the table holds (beyond, G is held at its edge).
    pub fn eccentricity_max(&self) -> f64 {
        self.key.eps_max
    }

    /// G(ε, α, ℓ) and its derivatives in α and ℓ (ℓ = log₁₀λ, clamped to the table: the
    /// derivative is zero beyond).
    fn interpolate(&self, eps: f64, alpha: f64, ell: f64) -> [[f64; 2]; 3] {
        let w = -(1.0 - eps.clamp(0.0, self.key.eps_max)).ln();
        let (w0, xw) = stencil(w / self.dw, self.n_w);
        let (ww, _) = lagrange4(xw);
        let ga = alpha.rem_euclid(TAU) / TAU * self.n_a as f64;
        let ia = (ga.floor() as usize).min(self.n_a - 1);
        let (wa, dwa) = lagrange4(ga - ia as f64 + 1.0);
        let inside = (LOG_LAMBDA_MIN..=LOG_LAMBDA_MAX).contains(&ell);
        let gl = (ell.clamp(LOG_LAMBDA_MIN, LOG_LAMBDA_MAX) - LOG_LAMBDA_MIN) / self.dl;
        let (l0, xl) = stencil(gl, self.n_l);
        let (wl, dwl) = lagrange4(xl);
        let mut out = [[0.0; 2]; 3];
        for (a, &we) in ww.iter().enumerate() {
            for b in 0..4 {
                let ka = (ia + self.n_a + b - 1) % self.n_a;
                let base = ((w0 + a) * self.n_a + ka) * self.n_l + l0;
                let line = &self.g[base..base + 4];
                let (mut s, mut sl) = ([0.0; 2], [0.0; 2]);
                for (c, v) in line.iter().enumerate() {
                    for k in 0..2 {
                        s[k] += wl[c] * v[k];
                        sl[k] += dwl[c] * v[k];
                    }
                }
                for k in 0..2 {
                    out[0][k] += we * wa[b] * s[k];
                    out[1][k] += we * dwa[b] * s[k];
                    out[2][k] += we * wa[b] * sl[k];
                }
            }
        }
        // d/dα = (n_a / 2π) d/dga; d/dℓ = d/dgl / dl.
        let sa = self.n_a as f64 / TAU;
        let sl = if inside { 1.0 / self.dl } else { 0.0 };
        for k in 0..2 {
            out[1][k] *= sa;
            out[2][k] *= sl;
        }
        out
    }

    /// Film force [N] at journal position (x, y) and velocity (vx, vy) with viscosity μ, and its
    /// derivative ∂(fx, fy)/∂(vx, vy) [N s/m] at fixed position. Non-finite input or μ ≤ 0 gives
    /// NaN and a zero Jacobian.
    pub fn force_and_velocity_jacobian(
        &self,
        x_m: f64,
        y_m: f64,
        vx_m_s: f64,
        vy_m_s: f64,
        viscosity_pa_s: f64,
    ) -> ([f64; 2], [[f64; 2]; 2]) {
        if ![x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s].iter().all(|v| v.is_finite()) || viscosity_pa_s <= 0.0
        {
            return ([f64::NAN; 2], [[0.0; 2]; 2]);
        }
        let c = self.key.geom.clearance_m;
        let e = planar_norm(x_m, y_m);
        // Along and across the eccentricity, as the direct solver's frame.
        let (cr, sr) = if e > 1e-12 * c { (x_m / e, y_m / e) } else { (1.0, 0.0) };
        let v_r = vx_m_s * cr + vy_m_s * sr;
        let v_t = -vx_m_s * sr + vy_m_s * cr;
        let speed = planar_norm(v_r, v_t);
        let k = viscosity_pa_s / (c * c * c);
        let eps = e / c;
        let (f_rt, b_rt) = if speed > 0.0 {
            let alpha = v_t.atan2(v_r);
            let ell = (viscosity_pa_s * speed * self.lambda_per_mu_v).log10();
            let ell = if ell.is_finite() { ell } else { LOG_LAMBDA_MAX };
            let [g, g_a, g_l] = self.interpolate(eps, alpha, ell);
            let (ca, sa) = (v_r / speed, v_t / speed);
            let q = k * speed;
            // ∂F/∂|v| = k (G + G_ℓ / ln 10), ∂F/∂α = q G_α; then to (v_r, v_t).
            let mut b = [[0.0; 2]; 2];
            for i in 0..2 {
                let ds = k * (g[i] + g_l[i] / LN_10);
                let da = k * g_a[i];
                b[i][0] = ca * ds - sa * da;
                b[i][1] = sa * ds + ca * da;
            }
            ([q * g[0], q * g[1]], b)
        } else {
            // At rest the film is linear in the velocity: the responses to unit v_r and v_t.
            let g0 = self.interpolate(eps, 0.0, LOG_LAMBDA_MIN)[0];
            let g1 = self.interpolate(eps, 0.5 * PI, LOG_LAMBDA_MIN)[0];
            ([0.0; 2], [[k * g0[0], k * g1[0]], [k * g0[1], k * g1[1]]])
        };
        // (v_rt, F_rt) = R (v_xy, F_xy) with R = [[cr, sr], [−sr, cr]]: B_xy = Rᵀ B_rt R.
        let f = [cr * f_rt[0] - sr * f_rt[1], sr * f_rt[0] + cr * f_rt[1]];
        (f, frame_jacobian([[cr, sr], [-sr, cr]], b_rt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    static TABLES: FilmTables = FilmTables::new();

    fn table() -> Arc<FilmTable> {
        TABLES.get(SfdGeometry::paper_table2(), FeSfdOptions::default(), TableGrid::default(), 0.9).unwrap()
    }

    /// xorshift64: a fixed, dependency-free sequence of test points.
    fn uniform(seed: &mut u64) -> f64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Against the direct solver with a fresh matrix and a cold cavitated set, at points off the
    /// grid all over the turn (both half-turns, so the mirroring is checked), ε up to the cutoff,
    /// squeeze from 1e-4 to 10 m/s (λ ≈ 6e-3 … 1e3) and 10–100 cP. Measured at the default grid:
    /// rms 0.17%, worst 3.0% (near ε = 0.86, where the direct film's own cavitated set moves a
    /// node at a time as the direction turns, and G has a kink at each).
    #[test]
    fn table_matches_the_direct_fe_film_off_the_grid() {
        let t = table();
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let mut fe = FeSfd::with_options(geom, FeSfdOptions::default()).unwrap();
        let mut seed = 12345u64;
        let (mut worst, mut sum2) = (0.0f64, 0.0);
        let n = 600;
        for _ in 0..n {
            let eps = 0.9 * uniform(&mut seed);
            let psi = TAU * uniform(&mut seed);
            let alpha = TAU * uniform(&mut seed);
            let speed = 10f64.powf(-4.0 + 5.0 * uniform(&mut seed));
            let mu = 0.01 + 0.09 * uniform(&mut seed);
            let (x, y) = (eps * c * psi.cos(), eps * c * psi.sin());
            let (vx, vy) = (speed * (psi + alpha).cos(), speed * (psi + alpha).sin());
            let want = fe.force_fresh(x, y, vx, vy, mu);
            let (got, _) = t.force_and_velocity_jacobian(x, y, vx, vy, mu);
            let err = (got[0] - want.fx_n).hypot(got[1] - want.fy_n) / want.fx_n.hypot(want.fy_n);
            worst = worst.max(err);
            sum2 += err * err;
        }
        let rms = (sum2 / n as f64).sqrt();
        assert!(rms < 3e-3, "rms relative error {rms:.2e}");
        assert!(worst < 0.05, "worst relative error {worst:.2e}");
    }

    /// The Jacobian is the derivative of the table's own force (central differences), and at
    /// rest it is the direct film's linear response (nothing cavitates at rest).
    #[test]
    fn jacobian_is_the_tables_derivative_and_the_direct_films_at_rest() {
        let t = table();
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let mu = 0.0305;
        for &(x, y, vx, vy) in
            &[(40e-6, -30e-6, 0.02, 0.05), (-90e-6, 60e-6, -0.3, 0.1), (5e-6, 0.0, 1e-3, -2e-3)]
        {
            let (_, b) = t.force_and_velocity_jacobian(x, y, vx, vy, mu);
            let h = 1e-5 * planar_norm(vx, vy);
            for j in 0..2 {
                let dv = if j == 0 { [h, 0.0] } else { [0.0, h] };
                let (fp, _) = t.force_and_velocity_jacobian(x, y, vx + dv[0], vy + dv[1], mu);
                let (fm, _) = t.force_and_velocity_jacobian(x, y, vx - dv[0], vy - dv[1], mu);
                let scale = planar_norm(b[0][j], b[1][j]).max(planar_norm(b[0][1 - j], b[1][1 - j]));
                for i in 0..2 {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    assert!((b[i][j] - fd).abs() < 1e-5 * scale, "B[{i}][{j}] {} vs {fd}", b[i][j]);
                }
            }
        }
        let mut fe = FeSfd::with_options(geom, FeSfdOptions::default()).unwrap();
        let (x, y) = (0.5 * c * 0.6, 0.5 * c * 0.8);
        let (_, b) = t.force_and_velocity_jacobian(x, y, 0.0, 0.0, mu);
        let (_, want) = fe.force_and_velocity_jacobian(x, y, 0.0, 0.0, mu);
        let scale = planar_norm(want[0][0], want[1][1]);
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (b[i][j] - want[i][j]).abs() < 2e-3 * scale,
                    "B[{i}][{j}] {} vs {}",
                    b[i][j],
                    want[i][j]
                );
            }
        }
    }

    #[test]
    fn one_table_a_damper_per_holder() {
        let (a, b) = (table(), table());
        assert!(Arc::ptr_eq(&a, &b));
        let other = TableGrid { direction_points: 16, ..TableGrid::default() };
        let bad = TABLES.get(SfdGeometry::paper_table2(), FeSfdOptions::default(), other, 1.5);
        assert!(matches!(bad, Err(TableError::Cutoff(_))), "{bad:?}");
        assert!(matches!(
            FilmTable::new(SfdGeometry::paper_table2(), FeSfdOptions::default(), other, 1.5),
            Err(TableError::Cutoff(_))
        ));
    }

    #[test]
    fn lagrange_weights_reproduce_cubics_and_their_slopes() {
        for &x in &[0.0, 0.3, 1.0, 1.7, 2.5, 3.0] {
            let (w, dw) = lagrange4(x);
            let f = |t: f64| 2.0 - t + 0.5 * t * t - 0.25 * t * t * t;
            let df = |t: f64| -1.0 + t - 0.75 * t * t;
            let v: f64 = (0..4).map(|k| w[k] * f(k as f64)).sum();
            let d: f64 = (0..4).map(|k| dw[k] * f(k as f64)).sum();
            assert!((v - f(x)).abs() < 1e-13, "value at {x}: {v} vs {}", f(x));
            assert!((d - df(x)).abs() < 1e-12, "slope at {x}: {d} vs {}", df(x));
        }
    }
}
