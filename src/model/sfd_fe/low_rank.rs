//! The low-rank layer: a cavitated set a few nodes away from the factor's, solved with the
//! factor and a small capacitance system instead of a re-factorisation, with the columns it needs
//! held for as long as the factor is.

use super::mesh::MeshData;
use super::workspace::{row_times, LowRank, LowRankTarget, Workspace, LR_COLUMNS, LR_MAX_DELTA, NO_SLOT};
use nalgebra::{Const, DimMin, SMatrix, SVector, ToTypenum};

/// Solves the k × k system `s` (row-major, LR_MAX_DELTA wide) for the first `nrhs` right-hand
/// sides in `u`, in place, padded to N × N with the identity. False if singular.
fn solve_capacitance<const N: usize>(
    k: usize,
    s: &[f64],
    u: &mut [[f64; LR_MAX_DELTA]; 3],
    nrhs: usize,
) -> bool
where
    Const<N>: DimMin<Const<N>, Output = Const<N>> + ToTypenum,
{
    let mut m = SMatrix::<f64, N, N>::identity();
    for i in 0..k {
        for j in 0..k {
            m[(i, j)] = s[i * LR_MAX_DELTA + j];
        }
    }
    let lu = m.lu();
    for rhs in u.iter_mut().take(nrhs) {
        let mut v = SVector::<f64, N>::zeros();
        for i in 0..k {
            v[i] = rhs[i];
        }
        if !lu.solve_mut(&mut v) || !v.iter().all(|x| x.is_finite()) {
            return false;
        }
        rhs[..k].copy_from_slice(&v.as_slice()[..k]);
    }
    true
}

/// K̂_{ij} of the unmodified matrix (0 off the sparsity pattern).
fn entry(md: &MeshData, asm: &[f64], i: usize, j: usize) -> f64 {
    let (lo, hi) = (md.row_ptr[i], md.row_ptr[i + 1]);
    md.col[lo..hi].iter().position(|&c| c == j).map_or(0.0, |p| asm[md.band_pos[lo + p]])
}

impl Workspace {
    /// Recomputes `lr.delta` from the current set; false if the set is too far from the
    /// factor's for the low-rank layer (too many nodes, or too many new columns).
    pub(super) fn update_delta(&mut self, md: &MeshData) -> bool {
        let lr = &mut self.lr;
        lr.delta.clear();
        let mut new_cols = 0;
        for i in 0..md.nf {
            if self.cav[i] != self.fcav[i] {
                if lr.delta.len() == LR_MAX_DELTA {
                    return false;
                }
                lr.delta.push(i);
                new_cols += usize::from(lr.slot_of[i] == NO_SLOT);
            }
        }
        // No weighing of the new columns against a re-factorisation: a re-factorisation drops
        // every held column, and a set that toggles between two states would then pay it on
        // every toggle, where the held columns make a toggle cost no solve at all.
        lr.n_cols + new_cols <= LR_COLUMNS
    }

    /// The responses (or one pressure) for the current set from the factor's (see [`LowRank`]);
    /// the solves made. The factor's responses must be valid.
    pub(super) fn low_rank(&mut self, md: &MeshData, target: LowRankTarget) -> Option<u64> {
        let nf = md.nf;
        let coupling_base = nf * md.w();
        let mut solves = 0;
        // Columns not held yet.
        for t in 0..self.lr.delta.len() {
            let d = self.lr.delta[t];
            if self.lr.slot_of[d] != NO_SLOT {
                continue;
            }
            self.x.fill(0.0);
            let mut first = d;
            if self.fcav[d] {
                // D₋: K̂'s column d over the factor's free rows.
                for e in md.row_ptr[d]..md.row_ptr[d + 1] {
                    let m = md.col[e];
                    if m != d && !self.fcav[m] {
                        self.x[m] = self.asm[md.band_pos[e]];
                        first = first.min(m);
                    }
                }
            } else {
                self.x[d] = 1.0;
            }
            self.solve_in_place_from(md, first);
            let slot = self.lr.n_cols;
            self.lr.cols[slot * nf..(slot + 1) * nf].copy_from_slice(&self.x);
            self.lr.slot_of[d] = slot as u16;
            self.lr.n_cols += 1;
            solves += 1;
        }
        let nrhs = match target {
            LowRankTarget::Responses => 3,
            LowRankTarget::Pressure([a, b, c]) => {
                // The pressure the factor's own set would give, corrected below.
                let r = &self.lr.base_resp;
                for i in 0..nf {
                    self.x[i] = a * r[i] + b * r[nf + i] + c * r[2 * nf + i];
                }
                1
            }
        };
        let (asm, fcav, rhs, x) = (&self.asm, &self.fcav, &self.rhs, &mut self.x);
        let LowRank { delta, slot_of, cols, base_resp, s: cap, u, .. } = &mut self.lr;
        let (delta, slot_of, cols, base_resp) = (&*delta, &*slot_of, &*cols, &*base_resp);
        let k = delta.len();
        // Scaled so that every entry is O(1): the multipliers λ = ks λ' and the D₋ rows / ks.
        let ks = self.max_diag;
        let col = |c: usize| {
            let s = slot_of[delta[c]] as usize;
            &cols[s * nf..(s + 1) * nf]
        };
        for r in 0..k {
            let d = delta[r];
            for c in 0..k {
                let dc = delta[c];
                let v = if !fcav[d] {
                    // Row of x_d = 0: Σ₊ λ z_d − Σ₋ x w_d.
                    if fcav[dc] {
                        -col(c)[d]
                    } else {
                        ks * col(c)[d]
                    }
                } else {
                    // Row d of K̂ x = b: a_d·x_F₀ + Σ₋ K̂_{d,j} xⱼ (a_d · column = row d of K̂
                    // times it, the column being 0 at d and at the factor's cavitated rows).
                    let a_col = row_times(md, asm, col(c), d);
                    if fcav[dc] {
                        (entry(md, asm, d, dc) - a_col) / ks
                    } else {
                        a_col
                    }
                };
                cap[r * LR_MAX_DELTA + c] = v;
            }
            for shape in 0..nrhs {
                // The factor's own solution y and the right-hand side g.
                let (y, g) = match target {
                    LowRankTarget::Responses => (
                        &base_resp[shape * nf..(shape + 1) * nf],
                        match shape {
                            0 => md.gc[d],
                            1 => md.gs[d],
                            _ => asm[coupling_base + d],
                        },
                    ),
                    LowRankTarget::Pressure(_) => (&x[..], rhs[d]),
                };
                u[shape][r] = if !fcav[d] { -y[d] } else { (g - row_times(md, asm, y, d)) / ks };
            }
        }
        let ok = match k {
            0..=4 => solve_capacitance::<4>(k, cap, u, nrhs),
            5..=8 => solve_capacitance::<8>(k, cap, u, nrhs),
            9..=16 => solve_capacitance::<16>(k, cap, u, nrhs),
            _ => solve_capacitance::<LR_MAX_DELTA>(k, cap, u, nrhs),
        };
        if !ok {
            return None;
        }
        for shape in 0..nrhs {
            let resp = match target {
                LowRankTarget::Responses => {
                    let resp = &mut self.resp[shape * nf..(shape + 1) * nf];
                    resp.copy_from_slice(&base_resp[shape * nf..(shape + 1) * nf]);
                    resp
                }
                LowRankTarget::Pressure(_) => &mut x[..],
            };
            for (c, &dc) in delta.iter().enumerate() {
                // x_F₀ += λ z (λ = ks u) for D₊, −xⱼ w for D₋.
                let coef = if fcav[dc] { -u[shape][c] } else { ks * u[shape][c] };
                for (x, z) in resp.iter_mut().zip(col(c)) {
                    *x += coef * z;
                }
            }
            for (c, &dc) in delta.iter().enumerate() {
                resp[dc] = if fcav[dc] { u[shape][c] } else { 0.0 };
            }
        }
        Some(solves)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Mesh, SfdGeometry};
    use super::*;

    /// A set that differs from the factor's in a few nodes, both ways (held at zero and
    /// released), gets from the low-rank layer the responses a factor of its own gives.
    #[test]
    fn low_rank_responses_match_a_factor_of_the_set() {
        let geom = SfdGeometry::paper_table2();
        let md = MeshData::new(&geom, Mesh::default());
        let nf = md.nf;
        let mut base = Workspace::new(&md);
        base.assemble(&md, 0.55);
        // The factor's set: a block of the film cavitated.
        for i in (nf / 3..2 * nf / 3).filter(|i| i % 4 != 1) {
            base.cav[i] = true;
        }
        base.pending_from = None;
        assert!(base.refactor(&md, 0).is_some());
        assert_eq!(base.compute_responses(&md), Some(3));
        let mut own = Workspace::new(&md);
        own.assemble(&md, 0.55);
        let mut changed = Vec::new();
        // D₊ and D₋ nodes spread over the ordering, added in rounds.
        for (round, nodes) in [vec![3usize], vec![nf / 3 + 2, 200], vec![nf / 3, 17, 2 * nf / 3 - 1, 301]]
            .into_iter()
            .enumerate()
        {
            for &d in &nodes {
                base.cav[d] = !base.cav[d];
                changed.push(d);
            }
            assert!(base.update_delta(&md), "round {round}");
            assert_eq!(base.lr.delta.len(), changed.len());
            let solves = base.compute_responses(&md).expect("capacitance system");
            assert_eq!(solves, nodes.len() as u64, "round {round}: one solve per new column");
            own.cav.copy_from_slice(&base.cav);
            assert!(own.refactor(&md, 0).is_some());
            own.lr.base_resp_valid = false;
            assert_eq!(own.compute_responses(&md), Some(3));
            let top = own.resp.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (i, (a, b)) in base.resp.iter().zip(&own.resp).enumerate() {
                assert!((a - b).abs() < 1e-10 * top, "round {round}, entry {i}: {a} vs {b}");
            }
            assert!(base.cav != base.fcav, "the base factor was kept");
        }
        // Back to the factor's set: no solve, the factor's own responses.
        for &d in &changed {
            base.cav[d] = !base.cav[d];
        }
        assert!(base.update_delta(&md) && base.lr.delta.is_empty());
        assert_eq!(base.compute_responses(&md), Some(0));
        assert_eq!(base.resp, base.lr.base_resp);
        // Too many differing nodes: the layer declines.
        for d in (0..nf).step_by(nf / (LR_MAX_DELTA + 2)).take(LR_MAX_DELTA + 1) {
            base.cav[d] = !base.cav[d];
        }
        assert!(!base.update_delta(&md));
    }
}
