//! The workspace of one factor: the assembled matrix, the factor, the cavitated sets, the held
//! responses and the low-rank layer's columns, all preallocated. The assembly and factor
//! (`factor`), the low-rank layer (`low_rank`) and the held responses (`responses`) work on it.

use super::mesh::MeshData;

/// Everything one factor needs, allocated once for its mesh (a solve allocates nothing).
pub(super) struct Workspace {
    /// Lower band of K̂_ff (row-major, width b+1, diagonal last), then Σ_D K̂_{i,D} per free node,
    /// then one dump slot for Dirichlet–Dirichlet pairs. Never modified by cavitation.
    pub(super) asm: Vec<f64>,
    /// Cholesky factor of K̂_ff with cavitated rows/cols replaced by identity: row k holds
    /// columns k − b..=k + b at `k·(2b + 1) + col + b − k`, the factor in the lower part
    /// (through the diagonal) and scratch above it; `dinv` holds the reciprocal diagonal.
    pub(super) l: Vec<f64>,
    pub(super) dinv: Vec<f64>,
    /// Three column buffers of b + 1 for the factorisation (the last entry of each stays 0, so
    /// a column shifted by one row still reads b values).
    pub(super) colbuf: Vec<f64>,
    /// The current cavitated set.
    pub(super) cav: Vec<bool>,
    /// The set the factor was built for; on the cached path `cav` may differ from it in the
    /// nodes of `lr.delta`, which the low-rank correction takes care of.
    pub(super) fcav: Vec<bool>,
    pub(super) lr: LowRank,
    pub(super) rhs: Vec<f64>,
    pub(super) x: Vec<f64>,
    /// (masked K̂)⁻¹ applied to the three right-hand-side shapes, gc, gs and the open-end
    /// coupling, each masked by the cavitated set, in that order (3 · nf). With the factor and
    /// set fixed the pressure is linear in (va, vb, P_a), so a solve is a combination of these.
    pub(super) resp: Vec<f64>,
    /// Whether `resp` (and `chk`, `free_mask`, `sums`) belong to the current factor and set.
    pub(super) resp_valid: bool,
    /// Per node, three coefficients (SoA: shape-major) on (gc, gs, coupling) of the quantity
    /// whose sign decides the set: the pressure at a free node, the reaction over `max_diag` at
    /// a cavitated one (see [`Workspace::held_set_force`]).
    pub(super) chk: Vec<f64>,
    /// 1 at free nodes, 0 at cavitated ones.
    pub(super) free_mask: Vec<f64>,
    pub(super) sums: HeldSums,
    /// Rows from which the factor is stale (None: up to date).
    pub(super) pending_from: Option<usize>,
    pub(super) has_matrix: bool,
    pub(super) ref_x_m: f64,
    pub(super) ref_y_m: f64,
    pub(super) ref_e_m: f64,
    pub(super) max_diag: f64,
}

/// (K̂_ff v)ᵢ with the unmodified matrix.
pub(super) fn row_times(md: &MeshData, asm: &[f64], v: &[f64], i: usize) -> f64 {
    let (lo, hi) = (md.row_ptr[i], md.row_ptr[i + 1]);
    md.col[lo..hi].iter().zip(&md.band_pos[lo..hi]).map(|(&j, &pos)| asm[pos] * v[j]).sum()
}

impl Workspace {
    pub(super) fn new(md: &MeshData) -> Self {
        let nf = md.nf;
        let w = md.w();
        Self {
            asm: vec![0.0; nf * w + nf + 1],
            l: vec![0.0; nf * (2 * md.b + 1)],
            colbuf: vec![0.0; 3 * (md.b + 1)],
            dinv: vec![0.0; nf],
            cav: vec![false; nf],
            fcav: vec![false; nf],
            lr: LowRank::new(nf),
            rhs: vec![0.0; nf],
            x: vec![0.0; nf],
            resp: vec![0.0; 3 * nf],
            resp_valid: false,
            chk: vec![0.0; 3 * nf],
            free_mask: vec![0.0; nf],
            sums: HeldSums::default(),
            pending_from: None,
            has_matrix: false,
            ref_x_m: 0.0,
            ref_y_m: 0.0,
            ref_e_m: 0.0,
            max_diag: 0.0,
        }
    }
}

/// Most nodes by which the current cavitated set may differ from the factor's before the rows are
/// re-factorised (the capacitance system is at most this size).
pub(super) const LR_MAX_DELTA: usize = 32;
/// Columns held for one factor: nodes that have differed from its set since it was built.
pub(super) const LR_COLUMNS: usize = 64;
pub(super) const NO_SLOT: u16 = u16::MAX;

/// A cavitated set that differs from the factor's in a few nodes, solved with the factor and a
/// small capacitance system instead of re-factorising (the Sherman–Morrison–Woodbury idea in its
/// bordered form). For the factor's set C₀ (free set F₀) and matrix M₀, and a set that differs in
/// D = D₊ ∪ D₋ (D₊: free in C₀, cavitated now; D₋: cavitated in C₀, free now):
///
/// * a node of D₊ is held at zero by a multiplier λ at its row: column z = M₀⁻¹ eᵢ;
/// * a node of D₋ borders the system with its row of K̂ over F₀, a = K̂[F₀, j]: column w = M₀⁻¹ a;
///
/// so that x_F₀ = y + Σ₊ λ z − Σ₋ xⱼ w with y = M₀⁻¹ b_F₀, and the |D| unknowns (λ, xⱼ) solve
/// the conditions x_D₊ = 0 and the D₋ rows of K̂ x = b. Each column costs one banded solve and is
/// kept for as long as the factor is, so a set that toggles a few boundary nodes back and forth
/// (the usual case inside a step sequence) costs no solve at all after the first time; the
/// responses for a new set are then 3 |D| n multiply-adds. More than `LR_MAX_DELTA` differing
/// nodes, or more than `LR_COLUMNS` columns held, re-factorise from the first differing row.
pub(super) struct LowRank {
    /// Nodes where `cav` and `fcav` differ, ascending.
    pub(super) delta: Vec<usize>,
    /// Column slot of each node (NO_SLOT: none yet).
    pub(super) slot_of: Vec<u16>,
    /// LR_COLUMNS columns of nf, zero at the factor's cavitated rows.
    pub(super) cols: Vec<f64>,
    pub(super) n_cols: usize,
    /// The factor's own responses (`resp` for the set `fcav`).
    pub(super) base_resp: Vec<f64>,
    pub(super) base_resp_valid: bool,
    /// The capacitance matrix (row-major, LR_MAX_DELTA wide) and three right-hand sides.
    pub(super) s: Vec<f64>,
    pub(super) u: [[f64; LR_MAX_DELTA]; 3],
}

impl LowRank {
    pub(super) fn new(nf: usize) -> Self {
        Self {
            delta: Vec::with_capacity(LR_MAX_DELTA),
            slot_of: vec![NO_SLOT; nf],
            cols: vec![0.0; LR_COLUMNS * nf],
            n_cols: 0,
            base_resp: vec![0.0; 3 * nf],
            base_resp_valid: false,
            s: vec![0.0; LR_MAX_DELTA * LR_MAX_DELTA],
            u: [[0.0; LR_MAX_DELTA]; 3],
        }
    }

    /// Forget the columns and responses (a new factor).
    pub(super) fn reset(&mut self) {
        self.delta.clear();
        self.slot_of.fill(NO_SLOT);
        self.n_cols = 0;
        self.base_resp_valid = false;
    }
}

/// What the low-rank layer computes: the three responses, or one pressure for right-hand-side
/// coefficients (a, b, c) on (gc, gs, coupling), into `x`.
#[derive(Clone, Copy)]
pub(super) enum LowRankTarget {
    Responses,
    Pressure([f64; 3]),
}

/// Sums over the nodes for one factor and cavitated set, with which a call that keeps the set
/// gets its force, power and velocity Jacobian without touching the nodes: with the set held the
/// pressure x = Σₖ coefₖ respₖ is linear in the right-hand side's coefficients (a, b, c).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct HeldSums {
    /// Σ_free respₖ,ᵢ gcᵢ (row 0) and Σ_free respₖ,ᵢ gsᵢ (row 1), k = shapes gc, gs, coupling.
    pub(super) free_resp_g: [[f64; 3]; 2],
    /// Σ_cav (K̂ respₖ)ᵢ.
    pub(super) cav_k_resp: [f64; 3],
    /// Σ_cav of the open-end coupling Σ_D K̂_{i,D}.
    pub(super) cav_coupling: f64,
    /// Σ_free (gc, gs) and Σ over all free-or-cavitated nodes (gc, gs).
    pub(super) free_g: [f64; 2],
    pub(super) all_g: [f64; 2],
    pub(super) cav_area: f64,
}
