//! The held responses: the factor's solutions for the three right-hand-side shapes (gc, gs and
//! the open-end coupling) under the current set, and the sums over the nodes with which a call
//! that keeps the set gets its force and power without touching the nodes.

use super::mesh::MeshData;
use super::workspace::{row_times, HeldSums, LowRankTarget, Workspace};

/// What a call gets from the held set: the sums of [`Workspace::evaluate`]'s node loop.
pub(super) struct NodeSums {
    /// Σ uᵢ gcᵢ and Σ uᵢ gsᵢ with u = P − P_a (−P_a at cavitated nodes).
    pub(super) ug: [f64; 2],
    /// Σ_free uᵢ (va gcᵢ + vb gsᵢ).
    pub(super) work: f64,
    /// Σ_cav (K̂ P)ᵢ.
    pub(super) sum_kp_cav: f64,
    pub(super) cav_area: f64,
}

impl Workspace {
    /// Fills `resp` for the current factor and set: the factor's own responses (three banded
    /// solves, once per factor), corrected by the low-rank layer if the set differs from the
    /// factor's (one solve per column not held yet). Returns the solves made; None if the
    /// capacitance system failed (then nothing is valid and the caller re-factorises).
    pub(super) fn compute_responses(&mut self, md: &MeshData) -> Option<u64> {
        let mut solves = 0;
        if !self.lr.base_resp_valid {
            for shape in 0..3 {
                self.base_response(md, shape);
            }
            self.lr.base_resp_valid = true;
            solves += 3;
        }
        if self.lr.delta.is_empty() {
            self.resp.copy_from_slice(&self.lr.base_resp);
        } else {
            solves += self.low_rank(md, LowRankTarget::Responses)?;
        }
        self.held_sums(md);
        self.resp_valid = true;
        Some(solves)
    }

    /// The factor's own response to right-hand-side shape `shape` (gc, gs, coupling): one solve.
    pub(super) fn base_response(&mut self, md: &MeshData, shape: usize) {
        let nf = md.nf;
        let coupling_base = nf * md.w();
        for i in 0..nf {
            let g = match shape {
                0 => md.gc[i],
                1 => md.gs[i],
                _ => self.asm[coupling_base + i],
            };
            self.x[i] = if self.fcav[i] { 0.0 } else { g };
        }
        self.solve_in_place(md);
        self.lr.base_resp[shape * nf..(shape + 1) * nf].copy_from_slice(&self.x);
    }

    /// Fills `chk`, `free_mask` and `sums` from the responses (≈ 25 nf operations, against the
    /// three solves of the responses, ≈ 12 b nf).
    fn held_sums(&mut self, md: &MeshData) {
        let nf = md.nf;
        let coupling = &self.asm[nf * md.w()..nf * md.w() + nf];
        let inv_diag = 1.0 / self.max_diag;
        let mut s = HeldSums::default();
        for i in 0..nf {
            let g = [md.gc[i], md.gs[i], coupling[i]];
            if self.cav[i] {
                for k in 0..3 {
                    let resp = &self.resp[k * nf..(k + 1) * nf];
                    let kr = row_times(md, &self.asm, resp, i);
                    self.chk[k * nf + i] = (kr - g[k]) * inv_diag;
                    s.cav_k_resp[k] += kr;
                }
                self.free_mask[i] = 0.0;
                s.cav_coupling += coupling[i];
                s.cav_area += md.nodal_area[i];
            } else {
                for k in 0..3 {
                    let r = self.resp[k * nf + i];
                    self.chk[k * nf + i] = r;
                    s.free_resp_g[0][k] += r * md.gc[i];
                    s.free_resp_g[1][k] += r * md.gs[i];
                }
                self.free_mask[i] = 1.0;
                s.free_g[0] += md.gc[i];
                s.free_g[1] += md.gs[i];
            }
            s.all_g[0] += md.gc[i];
            s.all_g[1] += md.gs[i];
        }
        self.sums = s;
    }

    /// The node sums for right-hand-side coefficients `coef` = (a, b, c) on (gc, gs, coupling)
    /// and squeeze velocities (va, vb), if the held factor and set are still the solution: no
    /// free pressure below −tol and no cavitated reaction below −tol · max_diag, the tolerances
    /// of [`Workspace::solve_cavitation`]. One pass of 3 multiply-adds a node replaces the
    /// combination, the set check with its sparse row products, and the force and power loops
    /// (0.5 µs a call at 32 × 10, `cargo bench --bench sfd`). None: a factorisation is
    /// pending, the responses are stale, or the set would change — the caller takes the full
    /// path.
    pub(super) fn held_set_force(
        &self,
        md: &MeshData,
        coef: [f64; 3],
        va: f64,
        vb: f64,
        p_a: f64,
    ) -> Option<NodeSums> {
        if self.pending_from.is_some() || !self.resp_valid {
            return None;
        }
        let nf = md.nf;
        let (c0, rest) = self.chk.split_at(nf);
        let (c1, c2) = rest.split_at(nf);
        let (mut lowest, mut largest) = (f64::INFINITY, 0.0f64);
        for i in 0..nf {
            let v = coef[0] * c0[i] + coef[1] * c1[i] + coef[2] * c2[i];
            lowest = if v < lowest { v } else { lowest };
            let p = v.abs() * self.free_mask[i];
            largest = if p > largest { p } else { largest };
        }
        let tol_p = 1e-10 * largest.max(p_a);
        if !(lowest >= -tol_p) {
            return None;
        }
        let s = &self.sums;
        let dot3 = |r: &[f64; 3]| r[0] * coef[0] + r[1] * coef[1] + r[2] * coef[2];
        let xg = [dot3(&s.free_resp_g[0]), dot3(&s.free_resp_g[1])];
        Some(NodeSums {
            ug: [xg[0] - p_a * s.all_g[0], xg[1] - p_a * s.all_g[1]],
            work: va * (xg[0] - p_a * s.free_g[0]) + vb * (xg[1] - p_a * s.free_g[1]),
            sum_kp_cav: dot3(&s.cav_k_resp) + p_a * s.cav_coupling,
            cav_area: s.cav_area,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FeSfd, Mesh, SfdGeometry};

    /// The cached path takes the pressure as a combination of held responses; at a position where
    /// the held matrix is exact it must give the direct solve's force, power and set, and it must
    /// solve nothing while the set stays.
    #[test]
    fn held_responses_reproduce_the_direct_solve() {
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let mut fe = FeSfd::new(geom, Mesh::default(), 0.05).unwrap();
        let (x, y) = (0.3 * c, -0.25 * c);
        let mut solves = Vec::new();
        // Squeeze directions all round: different cavitated sets, then repeats of the first.
        for (i, ang) in [0.3f64, 1.9, 3.5, 5.1, 0.3, 0.3, 0.3, 0.3].into_iter().enumerate() {
            let v = 0.02 * (1.0 + 0.1 * i.min(5) as f64);
            let (vx, vy) = (v * ang.cos(), v * ang.sin());
            let held = fe.force(x, y, vx, vy, 0.0305);
            solves.push(fe.counters().solves);
            let direct = fe.force_fresh(x, y, vx, vy, 0.0305);
            let scale = direct.fx_n.hypot(direct.fy_n);
            assert!(scale > 1.0, "case {i}: the film must carry load");
            assert!((held.fx_n - direct.fx_n).abs() < 1e-10 * scale, "case {i}: {held:?} vs {direct:?}");
            assert!((held.fy_n - direct.fy_n).abs() < 1e-10 * scale, "case {i}: {held:?} vs {direct:?}");
            assert!((held.power_loss_w - direct.power_loss_w).abs() < 1e-8 * direct.power_loss_w.abs());
            assert!((held.cavitated_fraction - direct.cavitated_fraction).abs() < 1e-12);
        }
        // Repeats of one call: once the first has its responses (from a factor of its own, or
        // through the low-rank layer), the next solve nothing.
        assert_eq!(solves[6], solves[5], "solves per call: {solves:?}");
        assert_eq!(solves[7], solves[5], "solves per call: {solves:?}");
        assert_eq!(fe.counters().matrix_updates, 1);

        // A call that keeps the set skips the nodes; the pressures asked for afterwards are
        // built from the held responses and match the direct solve's.
        let (vx, vy) = (0.0301 * 0.3f64.cos(), 0.0301 * 0.3f64.sin());
        fe.force(x, y, vx, vy, 0.0305);
        assert!(fe.p_pending.is_some(), "the held set should have answered");
        let held = fe.nodal_pressures_pa().to_vec();
        fe.force_fresh(x, y, vx, vy, 0.0305);
        assert!(fe.p_pending.is_none());
        let direct = fe.nodal_pressures_pa();
        let top = direct.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        assert!(top > geom.supply_pressure_pa, "the squeeze must raise the pressure");
        for (a, b) in held.iter().zip(direct) {
            assert!((a - b).abs() < 1e-9 * top, "{a} vs {b}");
        }
    }
}
