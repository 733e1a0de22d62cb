//! The assembly of K̂ at an eccentricity, and the banded Cholesky factor of the masked matrix:
//! built from a first changed row on or a slice of columns at a time, with its triangular solves.

use super::mesh::MeshData;
use super::workspace::Workspace;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four partial sums break the add-latency chain of the band inner products.
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Row k of the factor stores columns k − b..=k + b: where column c of row k sits.
#[inline]
fn band_at(b: usize, k: usize, c: usize) -> usize {
    k * (2 * b + 1) + c + b - k
}

/// Rounded update length for the t-th row below a column (t + 1 entries are needed; whole groups
/// of four keep the loops short, regular and vectorised).
#[inline]
fn update_len(b: usize, t: usize) -> usize {
    ((t + 4) & !3).min(b)
}

/// Row segment x −= u·p.
fn update1(row: &mut [f64], u: f64, p: &[f64]) {
    let mut chunks = row.chunks_exact_mut(4);
    for (d, pc) in (&mut chunks).zip(p.chunks_exact(4)) {
        for r in 0..4 {
            d[r] -= u * pc[r];
        }
    }
    let n4 = row.len() & !3;
    for (d, pv) in row[n4..].iter_mut().zip(&p[n4..]) {
        *d -= u * pv;
    }
}

/// Row segment x −= u·p + v·q.
fn update2(row: &mut [f64], u: f64, p: &[f64], v: f64, q: &[f64]) {
    let mut chunks = row.chunks_exact_mut(4);
    for ((d, pc), qc) in (&mut chunks).zip(p.chunks_exact(4)).zip(q.chunks_exact(4)) {
        for r in 0..4 {
            d[r] -= u * pc[r] + v * qc[r];
        }
    }
    let n4 = row.len() & !3;
    for ((d, pv), qv) in row[n4..].iter_mut().zip(&p[n4..]).zip(&q[n4..]) {
        *d -= u * pv + v * qv;
    }
}

/// Rows from..=kmax (uncavitated) of the factor take the rank-1 update of column j, gathered in
/// `col`.
fn rank1_rows(l: &mut [f64], cav: &[bool], b: usize, col: &[f64], j: usize, from: usize, kmax: usize) {
    for k in from..=kmax {
        if cav[k] {
            continue;
        }
        let t = k - j - 1;
        let base = band_at(b, k, j + 1);
        let n = update_len(b, t);
        update1(&mut l[base..base + n], col[t], &col[..n]);
    }
}

impl Workspace {
    /// K̂ = Σₑ (Hₑ³/12) Sₑ with H = h/c = 1 + ε cos θ'_c at the element centroid.
    pub(super) fn assemble(&mut self, md: &MeshData, eps_film: f64) {
        self.asm.fill(0.0);
        for el in &md.elements {
            let hh = 1.0 + eps_film * el.cos_c;
            let coef = hh * hh * hh / 12.0;
            for p in 0..6 {
                self.asm[el.target[p]] += coef * el.s[p];
            }
        }
        let w = md.w();
        self.max_diag = (0..md.nf).map(|i| self.asm[i * w + md.b]).fold(0.0, f64::max);
        self.has_matrix = true;
        self.pending_from = Some(0);
    }

    /// Banded Cholesky of the masked matrix from row `k0` on; rows above are unaffected by any
    /// change at or after `k0`. Returns false on a non-positive pivot.
    ///
    /// Right-looking, two columns at a time: after columns j and j + 1 are factorised, every row
    /// below is updated by both in one pass (a rank-2 update), so each row segment is loaded and
    /// stored once per two columns. Row k is stored over columns k − b..=k + b (see `l`), so an
    /// update may run past the diagonal into scratch: the lengths are rounded up to whole
    /// groups of four, which keeps the loops short, regular and vectorised: fewer loads and
    /// stores than a left-looking inner-product form (`cargo bench --bench sfd` times a
    /// re-factorisation with a third of the film cavitated and uncavitated; the kernel alone, on
    /// a plain band, takes half the time).
    fn factor_from(&mut self, md: &MeshData, k0: usize) -> bool {
        self.factor_begin(md, k0);
        self.factor_columns(md, k0, md.nf).is_some()
    }

    /// The first part of [`Workspace::factor_from`]: rows `k0..` from the assembled band,
    /// cavitated rows and columns masked to identity, and the columns before `k0` applied to them.
    pub(super) fn factor_begin(&mut self, md: &MeshData, k0: usize) {
        self.resp_valid = false;
        let (b, w, nf) = (md.b, md.w(), md.nf);
        let lw = 2 * b + 1;
        let (l, cav, asm) = (&mut self.l, &self.fcav, &self.asm);
        let c0 = &mut self.colbuf[..b + 1];
        // (Only the lower part: what lies above the diagonal is scratch, written and never read.)
        for k in k0..nf {
            let row = &mut l[k * lw..k * lw + w];
            if cav[k] {
                row.fill(0.0);
                row[b] = 1.0;
                continue;
            }
            // Columns before 0 are zero in the assembled band too.
            row.copy_from_slice(&asm[k * w..(k + 1) * w]);
            let lo = k.saturating_sub(b);
            for (v, &cv) in row[lo + b - k..b].iter_mut().zip(&cav[lo..k]) {
                *v = if cv { 0.0 } else { *v };
            }
        }
        // Columns before k0 that reach rows ≥ k0, applied to those rows only (rows above k0 keep
        // their factor; their entries in these columns are final).
        for j in k0.saturating_sub(b)..k0 {
            if cav[j] {
                continue;
            }
            let kmax = (j + b).min(nf - 1);
            c0[..b].fill(0.0);
            for k in j + 1..=kmax {
                let p = band_at(b, k, j);
                if k >= k0 {
                    l[p] *= self.dinv[j];
                }
                c0[k - j - 1] = l[p];
            }
            rank1_rows(l, cav, b, c0, j, k0, kmax);
        }
    }

    /// The columns of [`Workspace::factor_from`] from `j0` until at least `j_stop` (a pair of
    /// columns may run one past it), after [`Workspace::factor_begin`]; the columns can be taken
    /// in any number of such calls with the same result. Returns the next column to factorise,
    /// None on a non-positive pivot.
    pub(super) fn factor_columns(&mut self, md: &MeshData, j0: usize, j_stop: usize) -> Option<usize> {
        self.resp_valid = false;
        let (b, nf) = (md.b, md.nf);
        let (l, cav) = (&mut self.l, &self.fcav);
        let (c0, rest) = self.colbuf.split_at_mut(b + 1);
        let (c1, a0) = rest.split_at_mut(b + 1);
        // Factorises column j (its pending diagonal and entries), gathers it into `col`.
        let factor_column = |l: &mut [f64], dinv: &mut [f64], col: &mut [f64], j: usize| -> bool {
            let d = l[band_at(b, j, j)];
            // NaN or non-positive pivot: not SPD (cannot happen for H > 0; guard anyway).
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            let r = d.sqrt();
            l[band_at(b, j, j)] = r;
            let inv = 1.0 / r;
            dinv[j] = inv;
            let kmax = (j + b).min(nf - 1);
            for k in j + 1..=kmax {
                let p = band_at(b, k, j);
                l[p] *= inv;
                col[k - j - 1] = l[p];
            }
            col[kmax - j..b].fill(0.0);
            true
        };
        let mut j = j0;
        while j < j_stop.min(nf) {
            if cav[j] {
                self.dinv[j] = 1.0;
                j += 1;
                continue;
            }
            if !factor_column(l, &mut self.dinv, c0, j) {
                return None;
            }
            let kmax = (j + b).min(nf - 1);
            if j + 1 < nf && !cav[j + 1] {
                // Column j + 1 takes column j's update first, then is factorised itself.
                let l10 = c0[0];
                for k in j + 1..=kmax {
                    l[band_at(b, k, j + 1)] -= c0[k - j - 1] * l10;
                }
                if !factor_column(l, &mut self.dinv, c1, j + 1) {
                    return None;
                }
                // Rows j + 2..: both columns at once. a0 is column j from row j + 2 on.
                a0[..b].copy_from_slice(&c0[1..=b]);
                for k in j + 2..=(j + 1 + b).min(nf - 1) {
                    if cav[k] {
                        continue;
                    }
                    let t = k - j - 2;
                    let base = band_at(b, k, j + 2);
                    let n = update_len(b, t);
                    update2(&mut l[base..base + n], a0[t], &a0[..n], c1[t], &c1[..n]);
                }
                j += 2;
            } else {
                rank1_rows(l, cav, b, c0, j, j + 1, kmax);
                j += 1;
            }
        }
        Some(j)
    }

    /// x ← (masked K̂)⁻¹ x, masked by the factor's set `fcav` (x must be 0 on its rows).
    pub(super) fn solve_in_place(&mut self, md: &MeshData) {
        self.solve_in_place_from(md, 0);
    }

    /// [`Workspace::solve_in_place`] for an x that is 0 before row `first`: the forward sweep
    /// starts there (the rows before it would compute +0 from +0, so the bits are the same).
    pub(super) fn solve_in_place_from(&mut self, md: &MeshData, first: usize) {
        let (b, nf) = (md.b, md.nf);
        let lw = 2 * b + 1;
        let (l, x, cav) = (&self.l, &mut self.x, &self.fcav);
        // Cavitated rows are identity rows with zero right-hand side and zero columns below, so
        // their unknowns stay 0 in both sweeps: skip them.
        for i in first..nf {
            if cav[i] {
                continue;
            }
            let lo = i.saturating_sub(b);
            let row = i * lw + b - i;
            let s = x[i] - dot(&l[row + lo..row + i], &x[lo..i]);
            x[i] = s * self.dinv[i];
        }
        for i in (0..nf).rev() {
            if cav[i] {
                continue;
            }
            let xi = x[i] * self.dinv[i];
            x[i] = xi;
            let lo = i.saturating_sub(b);
            let row = i * lw + b - i;
            for (xk, lk) in x[lo..i].iter_mut().zip(&l[row + lo..row + i]) {
                *xk -= lk * xi;
            }
        }
    }

    /// Re-factorises for the current set from row `k0` (or the first row where the set differs
    /// from the factor's, if earlier); the new factor holds no columns yet. Returns the rows
    /// factorised, None on a non-positive pivot.
    pub(super) fn refactor(&mut self, md: &MeshData, k0: usize) -> Option<usize> {
        let nf = md.nf;
        let first_diff = (0..nf).find(|&i| self.cav[i] != self.fcav[i]).unwrap_or(nf);
        let k0 = k0.min(first_diff);
        self.fcav.copy_from_slice(&self.cav);
        self.lr.reset();
        self.factor_from(md, k0).then_some(nf - k0)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Mesh, SfdGeometry};
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn dense_masked(md: &MeshData, ws: &Workspace) -> DMatrix<f64> {
        let (nf, w, b) = (md.nf, md.w(), md.b);
        let mut a = DMatrix::zeros(nf, nf);
        for i in 0..nf {
            for j in i.saturating_sub(b)..=i {
                let v = ws.asm[i * w + j + b - i];
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
        }
        for i in 0..nf {
            if ws.cav[i] {
                for j in 0..nf {
                    a[(i, j)] = 0.0;
                    a[(j, i)] = 0.0;
                }
                a[(i, i)] = 1.0;
            }
        }
        a
    }

    #[test]
    fn band_cholesky_and_partial_refactor_match_dense_reference() {
        let geom = SfdGeometry::paper_table2();
        let md = MeshData::new(&geom, Mesh { n_circ: 12, n_axial: 3 });
        let mut ws = Workspace::new(&md);
        ws.assemble(&md, 0.6);
        let nf = md.nf;
        let rhs: Vec<f64> = (0..nf).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let check = |ws: &mut Workspace, k0: usize| {
            assert_eq!(ws.refactor(&md, k0), Some(nf - k0));
            let masked_rhs: Vec<f64> = (0..nf).map(|i| if ws.cav[i] { 0.0 } else { rhs[i] }).collect();
            ws.x.copy_from_slice(&masked_rhs);
            ws.solve_in_place(&md);
            let dense = dense_masked(&md, ws);
            let chol = dense.clone().cholesky().expect("SPD");
            let xr = chol.solve(&DVector::from_vec(masked_rhs));
            for i in 0..nf {
                assert!((ws.x[i] - xr[i]).abs() < 1e-10 * xr.amax().max(1.0), "row {i}");
            }
        };
        check(&mut ws, 0);
        // Change the set in the second half only and refactor from the first changed row.
        let mut first = nf;
        for i in (nf / 2..nf).step_by(3) {
            ws.cav[i] = true;
            first = first.min(i);
        }
        check(&mut ws, first);
        // Release one and cavitate an earlier one.
        ws.cav[first] = false;
        ws.cav[5] = true;
        check(&mut ws, 5);
    }
}
