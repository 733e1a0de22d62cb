//! The cavitated set: active-set iteration on the discrete complementarity problem (or the
//! clip-negative rule), each pass taking the pressure from the held responses, the low-rank layer
//! or a direct solve, and re-factorising from the first changed row when the set moves too far.

use super::mesh::MeshData;
use super::workspace::{row_times, LowRankTarget, Workspace};
use super::CavitationRule;

#[derive(Default)]
pub(super) struct LoopStats {
    pub(super) factorisations: u64,
    pub(super) factorised_rows: u64,
    pub(super) solves: u64,
    pub(super) set_changes: u64,
    pub(super) converged: bool,
    /// Σ over cavitated nodes of (K̂ P)ᵢ (full row, Dirichlet columns included), for Eq. 12.
    pub(super) sum_kp_cav: f64,
}

impl Workspace {
    /// (K̂_ff x)ᵢ with the unmodified matrix.
    fn row_times_x(&self, md: &MeshData, i: usize) -> f64 {
        row_times(md, &self.asm, &self.x, i)
    }

    /// Active-set iteration on the cavitated set; `self.rhs` holds the right-hand side with the
    /// open-end Dirichlet values moved over. On return `self.x` is the pressure (0 on cavitated
    /// nodes) for the final set.
    ///
    /// `coef`: the right-hand side's coefficients on (gc, gs, coupling). Given, the first pass
    /// takes the pressure as that combination of the held responses (3 nf multiply-adds instead
    /// of a banded solve, ≈ 4 b nf), computing them (three solves) if the factor or the set
    /// changed since; between matrix updates the set rarely changes, so most calls solve
    /// nothing. Passes after a set change, and every pass without `coef` (the cold reference
    /// path), solve directly.
    pub(super) fn solve_cavitation(
        &mut self,
        md: &MeshData,
        p_a: f64,
        rule: CavitationRule,
        max_iter: u32,
        coef: Option<[f64; 3]>,
    ) -> Option<LoopStats> {
        let nf = md.nf;
        let coupling_base = nf * md.w();
        let mut st = LoopStats::default();
        let mut passes = 0u32;
        loop {
            if let Some(k0) = self.pending_from.take() {
                let Some(rows) = self.refactor(md, k0) else {
                    self.has_matrix = false;
                    return None;
                };
                st.factorisations += 1;
                st.factorised_rows += rows as u64;
            }
            // Responses pay off only for a set that lasts: a set not held yet gets one pressure
            // (through the low-rank layer from the factor's responses, or a direct solve right
            // after a re-factorisation), and its responses once a call ends with the set it
            // started with (below), or when the Jacobian asks.
            let direct = match coef {
                Some([a, b, c]) if self.resp_valid => {
                    let (uc, rest) = self.resp.split_at(nf);
                    let (us, up) = rest.split_at(nf);
                    for i in 0..nf {
                        // Cavitated entries of the responses are 0, as the pressure there.
                        self.x[i] = a * uc[i] + b * us[i] + c * up[i];
                    }
                    false
                }
                Some(cf) if self.lr.base_resp_valid || !self.lr.delta.is_empty() => {
                    if !self.lr.base_resp_valid {
                        for shape in 0..3 {
                            self.base_response(md, shape);
                        }
                        self.lr.base_resp_valid = true;
                        st.solves += 3;
                    }
                    let Some(solves) = self.low_rank(md, LowRankTarget::Pressure(cf)) else {
                        self.pending_from = Some(nf);
                        continue;
                    };
                    st.solves += solves;
                    false
                }
                _ => true,
            };
            if direct {
                debug_assert!(self.cav == self.fcav, "a direct solve needs the factor's own set");
                for i in 0..nf {
                    self.x[i] = if self.cav[i] { 0.0 } else { self.rhs[i] };
                }
                self.solve_in_place(md);
                st.solves += 1;
            }
            passes += 1;
            if passes > max_iter {
                // Out of passes: this last solve is consistent with the set it used, but the set
                // itself may still violate the conditions.
                st.sum_kp_cav = (0..nf)
                    .filter(|&i| self.cav[i])
                    .map(|i| self.row_times_x(md, i) + p_a * self.asm[coupling_base + i])
                    .sum();
                st.converged = false;
                return Some(st);
            }

            // Tolerances relative to the pressure level, so round-off never toggles a node.
            let pscale = self.x.iter().fold(p_a, |acc, v| acc.max(v.abs()));
            let tol_p = 1e-10 * pscale;
            let tol_r = 1e-10 * pscale * self.max_diag;
            let mut first_change = nf;
            let mut sum_kp = 0.0;
            for i in 0..nf {
                if !self.cav[i] {
                    if self.x[i] < -tol_p {
                        self.cav[i] = true;
                        first_change = first_change.min(i);
                    }
                } else {
                    let kx = self.row_times_x(md, i);
                    sum_kp += kx + p_a * self.asm[coupling_base + i];
                    // Reaction r = (K̂ P − g)ᵢ = (K̂_ff x)ᵢ − rhsᵢ; negative means fluid would
                    // accumulate at a node held at cavitation pressure, so release it.
                    if rule == CavitationRule::Complementarity && kx - self.rhs[i] < -tol_r {
                        self.cav[i] = false;
                        first_change = first_change.min(i);
                    }
                }
            }
            st.sum_kp_cav = sum_kp;
            if first_change == nf {
                st.converged = true;
                if let (Some([a, b, c]), 1, false) = (coef, passes, self.resp_valid) {
                    // The set has lasted from the previous call into this one: its responses,
                    // so that the next calls take the held path. (They use `x` as scratch: the
                    // pressure is then taken from them, the same to round-off.)
                    let Some(n) = self.compute_responses(md) else {
                        // The capacitance system failed (and `x` is gone): re-factorise and solve.
                        self.pending_from = Some(nf);
                        continue;
                    };
                    st.solves += n;
                    let (uc, rest) = self.resp.split_at(nf);
                    let (us, up) = rest.split_at(nf);
                    for i in 0..nf {
                        self.x[i] = a * uc[i] + b * us[i] + c * up[i];
                    }
                }
                return Some(st);
            }
            st.set_changes += 1;
            // With the responses' coefficients the low-rank layer takes a set close to the
            // factor's; otherwise (or too far) the rows re-factorise from the first change.
            self.resp_valid = false;
            if coef.is_none() || !self.update_delta(md) {
                self.pending_from = Some(first_change);
            }
        }
    }
}
