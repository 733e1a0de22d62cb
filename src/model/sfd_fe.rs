//! Finite-element squeeze-film damper (SFD) with film cavitation — the paper's Section 2.2,
//! Eqs. 7–12, Figs. 3–4, with the Section 3 economies.
//!
//! What it does: for a journal centre (x, y) and velocity (vx, vy) relative to the damper centre it
//! solves the incompressible Reynolds equation `∇·(h³/12μ ∇P) = ∂h/∂t` (Eq. 7) on the unwrapped
//! half-film (circumference 2πR × half length L/2, mid-plane symmetry) with linear triangles
//! (functional Eq. 8, element system Eq. 9), clips the film to P ≥ 0 absolute (cavitation), and
//! returns the force on the journal (Eq. 11), both halves of the film, and the viscous power
//! loss (Eq. 12).
//!
//! What it leaves to others: the o-ring in parallel, switching the film off above eccentricity
//! ratio 0.9 and the housing contact beyond 1 (the caller; [`SfdForce::eccentricity_ratio`] is
//! returned for that), the viscosity–temperature law (viscosity is an argument of every call),
//! and fluid inertia (not in Eq. 7).
//!
//! Choices (see the items for detail):
//! * Mesh frame follows the maximum film thickness (Fig. 4): θ' = 0 on the max-film line, so
//!   h = c + e cos θ' and the stiffness matrix depends on |e| only, never on the attitude. Each
//!   rectangular cell is split into two right triangles, the diagonal mirrored between the two
//!   half-circumferences so the mesh is symmetric about the θ' = 0 and θ' = π lines.
//! * Element stiffness uses h at the element centroid (exact h, not a nodal average); the squeeze
//!   load ∫ −ḣ Nᵢ dA and the force integral ∫ (P − P_a) Nᵢ (cos θ', sin θ') dA use the same nodal
//!   vectors, integrated with a degree-5 seven-point triangle rule (Eq. 11's integrand with a
//!   better rule than its centroid sum), so the discrete force is the exact transpose of the
//!   discrete load: the Eq. 12 dissipation equals the journal's work −F·v when P_a = 0 or nothing
//!   cavitates, and is smaller by 2 P_a Σ_cav rᵢ otherwise (work spent opening the cavity against
//!   the supply pressure).
//! * The matrix is scaled by μ/c³ (K̂ = μK/c³ depends on ε only), so viscosity changes never
//!   re-factorise.
//! * Cavitation: active-set iteration on the discrete complementarity problem
//!   P ≥ 0, r = K P − f ≥ 0, P·r = 0 at non-Dirichlet nodes (see [`CavitationRule`]), warm-started
//!   from the previous call's cavitated set. Cavitated nodes are Dirichlet P = 0 rows (identity
//!   rows) inside the same band. A set within 32 nodes of the factor's is solved with that factor
//!   and a small capacitance system ([`LowRank`]); a set further away re-factorises from its first
//!   changed row on.
//! * Linear algebra: banded Cholesky written here. The circumferential wrap is absorbed by a
//!   zig-zag ordering of the stations (s₀, s₀−1, s₀+1, s₀−2, …) so neighbours are at most two
//!   stations apart: half-bandwidth 2·n_axial + 1.
//! * Economy of the paper's Section 3: K is re-assembled and re-factorised only when the journal
//!   has moved more than a fraction (5 % default) of the clearance since the last update; between
//!   updates only the right-hand side changes, and the mesh is still turned to the current
//!   attitude. Under the |e| criterion the matrix is assembled at levels of |e|, and
//!   [`FeSfd::prepare`] (the rig calls it at each tick's end) factorises the next level ahead of
//!   need. `force` does not allocate.
//! * Caveat measured in the tests: the stale-matrix error is set by the change of |e|, not by the
//!   displacement. On a whirl orbit the paper's 5 % rule stays within 0.6 % of the fresh solution,
//!   but on a radial approach to ε = 0.85 it reaches ~47 %; [`RefactorCriterion::MinFilmRelative`]
//!   at 1 % keeps both within ~2.5 % with fewer updates than the paper's rule on the whirl.

use crate::model::planar_norm;
use nalgebra::{Const, DimMin, SMatrix, SVector, ToTypenum};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use thiserror::Error;

/// Film eccentricity ratio used in the film thickness is clamped to this value so the film stays
/// positive-definite even if the caller lets the journal reach the housing; the caller is expected
/// to switch the film off well before (0.9 in the paper).
pub const MAX_FILM_ECCENTRICITY_RATIO: f64 = 0.995;

/// Errors from constructing the damper.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SfdError {
    #[error("SFD geometry `{name}` must be finite and > 0, got {value}")]
    InvalidGeometry { name: &'static str, value: f64 },
    #[error("SFD supply pressure must be finite and >= 0 Pa, got {0}")]
    InvalidSupplyPressure(f64),
    #[error("SFD mesh {n_circ}x{n_axial} invalid: n_circ must be even and >= 4, n_axial >= 1, n_circ*n_axial <= 4_000_000")]
    InvalidMesh { n_circ: usize, n_axial: usize },
    #[error("SFD refactor fraction must be finite and >= 0, got {0}")]
    InvalidRefactorFraction(f64),
    #[error("SFD max_cavitation_iterations must be >= 1")]
    InvalidIterationLimit,
}

/// Damper geometry (paper Table 2) and oil supply pressure at the open ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SfdGeometry {
    /// Journal radius R.
    pub radius_m: f64,
    /// Full axial length L (the FE model meshes L/2).
    pub length_m: f64,
    /// Radial clearance c.
    pub clearance_m: f64,
    /// Absolute supply pressure P_a at the open ends; cavitation is at 0 Pa absolute.
    pub supply_pressure_pa: f64,
}

impl SfdGeometry {
    /// Table 2 of the paper: R = 5 cm, L = 2.5 cm, c = 0.127 mm, P_a = 0.2 MPa.
    pub fn paper_table2() -> Self {
        Self { radius_m: 0.05, length_m: 0.025, clearance_m: 0.127e-3, supply_pressure_pa: 0.2e6 }
    }

    pub fn validate(&self) -> Result<(), SfdError> {
        for (name, value) in
            [("radius_m", self.radius_m), ("length_m", self.length_m), ("clearance_m", self.clearance_m)]
        {
            if !(value.is_finite() && value > 0.0) {
                return Err(SfdError::InvalidGeometry { name, value });
            }
        }
        if !(self.supply_pressure_pa.is_finite() && self.supply_pressure_pa >= 0.0) {
            return Err(SfdError::InvalidSupplyPressure(self.supply_pressure_pa));
        }
        Ok(())
    }
}

/// Eccentricity ratio |(x, y)| / c of a journal centre.
pub fn eccentricity_ratio(geom: &SfdGeometry, x_m: f64, y_m: f64) -> f64 {
    planar_norm(x_m, y_m) / geom.clearance_m
}

/// Mesh divisions of the half-film: `n_circ` around the circumference, `n_axial` over L/2.
/// The paper's mesh is 32 × 10 (640 triangles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mesh {
    pub n_circ: usize,
    pub n_axial: usize,
}

impl Default for Mesh {
    fn default() -> Self {
        Self { n_circ: 32, n_axial: 10 }
    }
}

/// When the cached matrix is re-assembled and re-factorised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RefactorCriterion {
    /// The paper's rule: journal centre moved more than `fraction · c` since the last update.
    #[default]
    JournalDisplacement,
    /// |e| changed by more than `fraction · c`. Because the mesh follows the attitude, K depends
    /// on |e| only, so a pure whirl at constant |e| never needs an update; same film error bound
    /// as the paper's rule, fewer updates.
    EccentricityChange,
    /// |e| changed by more than `fraction · h_min`, h_min = c − |e| at the last update: bounds the
    /// relative film-thickness error at the minimum film, where the stale matrix hurts most.
    MinFilmRelative,
}

/// How the cavitated set is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CavitationRule {
    /// Discrete Reynolds (Swift–Stieber) condition, the minimiser of Eq. 8 subject to P ≥ 0:
    /// every free node has P ≥ 0 and every cavitated node (P = 0) has a non-negative reaction
    /// r = (K P − f)ᵢ ≥ 0, i.e. the fluid arriving at it by pressure flow plus squeeze is not
    /// positive, so it cannot fill. The solution is unique (K is an M-matrix), so it does not
    /// depend on the warm start; both tests are applied in each active-set pass.
    #[default]
    Complementarity,
    /// The paper's literal back-substitution: solve, set negative pressures to zero, re-solve
    /// until no free node is negative; never releases a node. Because it never releases, it must
    /// start from an empty set each call (history independence), so it re-factorises every
    /// call; it also over-cavitates slightly compared with `Complementarity`.
    ClipNegative,
}

/// All construction options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeSfdOptions {
    pub mesh: Mesh,
    /// Fraction used by `refactor_criterion`. 0 re-factorises on any motion. The default is the
    /// paper's rule (Section 3: journal displacement, 5% of the clearance); the bundled config
    /// takes 1% of |e|'s change instead (`sfd.fe_refactor_fraction` and
    /// `sfd.fe_refactor_criterion` record the measurements why).
    pub refactor_fraction: f64,
    pub refactor_criterion: RefactorCriterion,
    pub cavitation_rule: CavitationRule,
    /// Cap on active-set passes per call (counted in [`SfdCounters::unconverged_calls`]).
    pub max_cavitation_iterations: u32,
}

impl Default for FeSfdOptions {
    fn default() -> Self {
        Self {
            mesh: Mesh::default(),
            refactor_fraction: 0.05,
            refactor_criterion: RefactorCriterion::JournalDisplacement,
            cavitation_rule: CavitationRule::Complementarity,
            max_cavitation_iterations: 200,
        }
    }
}

/// Film force on the journal (both film halves) and the film's viscous power loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SfdForce {
    pub fx_n: f64,
    pub fy_n: f64,
    /// Along the eccentricity, positive outward from the damper centre to the journal centre
    /// (the x axis when the journal is centred).
    pub radial_n: f64,
    /// Perpendicular to the eccentricity, positive counter-clockwise (forward whirl direction).
    pub tangential_n: f64,
    /// Eq. 12 over both halves of the film, ≥ 0.
    pub power_loss_w: f64,
    /// Film area fraction (lumped nodal areas) at cavitation pressure.
    pub cavitated_fraction: f64,
    /// |(x, y)| / c as given (not clamped).
    pub eccentricity_ratio: f64,
}

impl SfdForce {
    fn nan(eccentricity_ratio: f64) -> Self {
        Self {
            fx_n: f64::NAN,
            fy_n: f64::NAN,
            radial_n: f64::NAN,
            tangential_n: f64::NAN,
            power_loss_w: f64::NAN,
            cavitated_fraction: f64::NAN,
            eccentricity_ratio,
        }
    }
}

/// Work counters of the cached path (`force` only), for benchmarking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SfdCounters {
    pub calls: u64,
    /// Re-assemblies of K (each followed by a full factorisation).
    pub matrix_updates: u64,
    /// Factorisations, full or partial (from the first changed row).
    pub factorisations: u64,
    /// Rows factorised in total (a full factorisation is n_circ · n_axial rows).
    pub factorised_rows: u64,
    /// Triangular solve pairs.
    pub solves: u64,
    /// Active-set passes that changed the cavitated set (cavitation iterations).
    pub cavitation_iterations: u64,
    /// Calls that hit `max_cavitation_iterations` without a consistent set.
    pub unconverged_calls: u64,
    /// Matrix updates that took a factor prepared ahead by [`FeSfd::prepare`] (counted in
    /// `matrix_updates`; their rows are not in `factorisations` and `factorised_rows` unless a
    /// call had to finish them).
    pub prepared_adoptions: u64,
    /// Rows factorised by `prepare`, adopted or not (on the caller's thread).
    pub prepared_rows: u64,
    /// Adoptions that waited for the preparing thread, and that built the factor themselves
    /// because the thread had not started it.
    pub prepared_waits: u64,
    pub prepared_built_here: u64,
}

// ---------------------------------------------------------------------------------------------
// Mesh data (independent of the journal state)

/// Lower-triangle local pairs of a 3-node element, in the order of `Element::s` and `target`.
const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 0), (2, 0), (2, 1)];

struct Element {
    /// Natural node ids (station · (n_axial + 1) + axial index).
    nodes: [usize; 3],
    /// cos θ' at the centroid, where h = c (1 + ε cos θ') is evaluated (fixed in the mesh frame).
    cos_c: f64,
    /// A ∇Nₖ·∇Nₗ for `PAIRS` (the element stiffness for unit h³/12).
    s: [f64; 6],
    /// Where each pair is summed in the assembly buffer: band entry, open-end coupling, or dump.
    target: [usize; 6],
}

struct MeshData {
    n_circ: usize,
    /// Unknowns: all nodes off the open end (axial index 1..=n_axial).
    nf: usize,
    /// Half-bandwidth.
    b: usize,
    elements: Vec<Element>,
    /// Free index → natural node id.
    node_of_free: Vec<usize>,
    /// ∫ Nᵢ cos θ' dA and ∫ Nᵢ sin θ' dA over the half-film, free numbering.
    gc: Vec<f64>,
    gs: Vec<f64>,
    /// Lumped nodal areas, free numbering, and the half-film area.
    nodal_area: Vec<f64>,
    half_area: f64,
    /// Sparse rows of K̂_ff (structural neighbours only, ~7 per row instead of the 2b + 1 band
    /// entries) for the reaction test: row i spans `row_ptr[i]..row_ptr[i+1]` of `col` and
    /// `band_pos` (where the value sits in the assembled lower band).
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    band_pos: Vec<usize>,
}

/// Seven-point degree-5 rule on a triangle (Radon): barycentric point and weight (fraction of A).
fn triangle_rule7() -> [([f64; 3], f64); 7] {
    let r15 = 15f64.sqrt();
    let a1 = (6.0 - r15) / 21.0;
    let b1 = (9.0 + 2.0 * r15) / 21.0;
    let w1 = (155.0 - r15) / 1200.0;
    let a2 = (6.0 + r15) / 21.0;
    let b2 = (9.0 - 2.0 * r15) / 21.0;
    let w2 = (155.0 + r15) / 1200.0;
    let t = 1.0 / 3.0;
    [
        ([t, t, t], 9.0 / 40.0),
        ([b1, a1, a1], w1),
        ([a1, b1, a1], w1),
        ([a1, a1, b1], w1),
        ([b2, a2, a2], w2),
        ([a2, b2, a2], w2),
        ([a2, a2, b2], w2),
    ]
}

impl MeshData {
    fn new(geom: &SfdGeometry, mesh: Mesh) -> Self {
        let (n, m) = (mesh.n_circ, mesh.n_axial);
        let r = geom.radius_m;
        let ds = 2.0 * PI * r / n as f64;
        let dz = 0.5 * geom.length_m / m as f64;
        let nn = n * (m + 1);
        let nf = n * m;
        let b = 2 * m + 1;
        let w = b + 1;

        // Zig-zag station order starting a quarter turn from the max-film line: neighbours stay
        // within two positions (bandwidth), and the lines θ' = 0, π — where a whirl's cavitation
        // boundaries sit — land mid-ordering, so set changes there re-factorise about half the rows.
        let s0 = n / 4;
        let mut pos_of_station = vec![0usize; n];
        pos_of_station[s0] = 0;
        for k in 1..n / 2 {
            pos_of_station[(s0 + n - k) % n] = 2 * k - 1;
            pos_of_station[(s0 + k) % n] = 2 * k;
        }
        pos_of_station[(s0 + n / 2) % n] = n - 1;

        let mut free_of_node = vec![usize::MAX; nn];
        let mut node_of_free = vec![0usize; nf];
        for i in 0..n {
            for j in 1..=m {
                let f = pos_of_station[i] * m + (j - 1);
                free_of_node[i * (m + 1) + j] = f;
                node_of_free[f] = i * (m + 1) + j;
            }
        }

        let rule = triangle_rule7();
        let coupling_base = nf * w;
        let dump = coupling_base + nf;
        let mut elements = Vec::with_capacity(2 * n * m);
        let mut gc_nat = vec![0.0; nn];
        let mut gs_nat = vec![0.0; nn];
        let mut area_nat = vec![0.0; nn];
        let node = |i: usize, j: usize| (i % n) * (m + 1) + j;
        for i in 0..n {
            for j in 0..m {
                let (s_lo, s_hi) = (i as f64 * ds, (i + 1) as f64 * ds);
                let (z_lo, z_hi) = (j as f64 * dz, (j + 1) as f64 * dz);
                let c00 = (node(i, j), s_lo, z_lo);
                let c10 = (node(i + 1, j), s_hi, z_lo);
                let c11 = (node(i + 1, j + 1), s_hi, z_hi);
                let c01 = (node(i, j + 1), s_lo, z_hi);
                // Mirror the diagonal on the second half so the mesh is symmetric about θ' = 0, π.
                let tris = if i < n / 2 {
                    [[c00, c10, c11], [c00, c11, c01]]
                } else {
                    [[c00, c10, c01], [c10, c11, c01]]
                };
                for t in tris {
                    let (x, y) = ([t[0].1, t[1].1, t[2].1], [t[0].2, t[1].2, t[2].2]);
                    let det = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
                    let area = 0.5 * det.abs();
                    let bb = [y[1] - y[2], y[2] - y[0], y[0] - y[1]];
                    let cc = [x[2] - x[1], x[0] - x[2], x[1] - x[0]];
                    let nodes = [t[0].0, t[1].0, t[2].0];
                    let mut s = [0.0; 6];
                    let mut target = [dump; 6];
                    for (p, &(k, l)) in PAIRS.iter().enumerate() {
                        s[p] = (bb[k] * bb[l] + cc[k] * cc[l]) / (2.0 * det.abs());
                        let (fk, fl) = (free_of_node[nodes[k]], free_of_node[nodes[l]]);
                        target[p] = match (fk != usize::MAX, fl != usize::MAX) {
                            (true, true) => {
                                let (row, col) = (fk.max(fl), fk.min(fl));
                                assert!(row - col <= b, "mesh numbering exceeds the band");
                                row * w + (col + b - row)
                            }
                            (true, false) => coupling_base + fk,
                            (false, true) => coupling_base + fl,
                            (false, false) => dump,
                        };
                    }
                    for &(lam, wq) in &rule {
                        let sq = lam[0] * x[0] + lam[1] * x[1] + lam[2] * x[2];
                        let (sn, cs) = (sq / r).sin_cos();
                        for k in 0..3 {
                            gc_nat[nodes[k]] += area * wq * lam[k] * cs;
                            gs_nat[nodes[k]] += area * wq * lam[k] * sn;
                        }
                    }
                    for &nd in &nodes {
                        area_nat[nd] += area / 3.0;
                    }
                    let cos_c = ((x[0] + x[1] + x[2]) / (3.0 * r)).cos();
                    elements.push(Element { nodes, cos_c, s, target });
                }
            }
        }
        let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); nf];
        for el in &elements {
            for &na in &el.nodes {
                for &nb in &el.nodes {
                    let (fa, fb) = (free_of_node[na], free_of_node[nb]);
                    if fa != usize::MAX && fb != usize::MAX {
                        nbrs[fa].push(fb);
                    }
                }
            }
        }
        let (mut row_ptr, mut col, mut band_pos) = (vec![0usize], Vec::new(), Vec::new());
        for (i, list) in nbrs.iter_mut().enumerate() {
            list.sort_unstable();
            list.dedup();
            for &j in list.iter() {
                let (r, cc) = (i.max(j), i.min(j));
                col.push(j);
                band_pos.push(r * w + cc + b - r);
            }
            row_ptr.push(col.len());
        }
        let gc = node_of_free.iter().map(|&nd| gc_nat[nd]).collect();
        let gs = node_of_free.iter().map(|&nd| gs_nat[nd]).collect();
        let nodal_area = node_of_free.iter().map(|&nd| area_nat[nd]).collect();
        Self {
            n_circ: n,
            nf,
            b,
            elements,
            node_of_free,
            gc,
            gs,
            nodal_area,
            half_area: 2.0 * PI * r * 0.5 * geom.length_m,
            row_ptr,
            col,
            band_pos,
        }
    }

    fn w(&self) -> usize {
        self.b + 1
    }

    /// A banded solve's cost in rows of factorisation: 2 b nf multiply-adds against ≈ b²/2 a row.
    fn solve_rows(&self) -> usize {
        (4 * self.nf).div_ceil(self.b)
    }
}

// ---------------------------------------------------------------------------------------------
// Workspace: assembled matrix, factor, cavitated set, vectors (all preallocated)

struct Workspace {
    /// Lower band of K̂_ff (row-major, width b+1, diagonal last), then Σ_D K̂_{i,D} per free node,
    /// then one dump slot for Dirichlet–Dirichlet pairs. Never modified by cavitation.
    asm: Vec<f64>,
    /// Cholesky factor of K̂_ff with cavitated rows/cols replaced by identity: row k holds
    /// columns k − b..=k + b at `k·(2b + 1) + col + b − k`, the factor in the lower part
    /// (through the diagonal) and scratch above it; `dinv` holds the reciprocal diagonal.
    l: Vec<f64>,
    dinv: Vec<f64>,
    /// Three column buffers of b + 1 for the factorisation (the last entry of each stays 0, so
    /// a column shifted by one row still reads b values).
    colbuf: Vec<f64>,
    /// The current cavitated set.
    cav: Vec<bool>,
    /// The set the factor was built for; on the cached path `cav` may differ from it in the
    /// nodes of `lr.delta`, which the low-rank correction takes care of.
    fcav: Vec<bool>,
    lr: LowRank,
    rhs: Vec<f64>,
    x: Vec<f64>,
    /// (masked K̂)⁻¹ applied to the three right-hand-side shapes, gc, gs and the open-end
    /// coupling, each masked by the cavitated set, in that order (3 · nf). With the factor and
    /// set fixed the pressure is linear in (va, vb, P_a), so a solve is a combination of these.
    resp: Vec<f64>,
    /// Whether `resp` (and `chk`, `free_mask`, `sums`) belong to the current factor and set.
    resp_valid: bool,
    /// Per node, three coefficients (SoA: shape-major) on (gc, gs, coupling) of the quantity
    /// whose sign decides the set: the pressure at a free node, the reaction over `max_diag` at
    /// a cavitated one (see [`Workspace::held_set_force`]).
    chk: Vec<f64>,
    /// 1 at free nodes, 0 at cavitated ones.
    free_mask: Vec<f64>,
    sums: HeldSums,
    /// Rows from which the factor is stale (None: up to date).
    pending_from: Option<usize>,
    has_matrix: bool,
    ref_x_m: f64,
    ref_y_m: f64,
    ref_e_m: f64,
    max_diag: f64,
}

/// Most nodes by which the current cavitated set may differ from the factor's before the rows are
/// re-factorised (the capacitance system is at most this size).
const LR_MAX_DELTA: usize = 32;
/// Columns held for one factor: nodes that have differed from its set since it was built.
const LR_COLUMNS: usize = 64;
const NO_SLOT: u16 = u16::MAX;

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
struct LowRank {
    /// Nodes where `cav` and `fcav` differ, ascending.
    delta: Vec<usize>,
    /// Column slot of each node (NO_SLOT: none yet).
    slot_of: Vec<u16>,
    /// LR_COLUMNS columns of nf, zero at the factor's cavitated rows.
    cols: Vec<f64>,
    n_cols: usize,
    /// The factor's own responses (`resp` for the set `fcav`).
    base_resp: Vec<f64>,
    base_resp_valid: bool,
    /// The capacitance matrix (row-major, LR_MAX_DELTA wide) and three right-hand sides.
    s: Vec<f64>,
    u: [[f64; LR_MAX_DELTA]; 3],
}

impl LowRank {
    fn new(nf: usize) -> Self {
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
    fn reset(&mut self) {
        self.delta.clear();
        self.slot_of.fill(NO_SLOT);
        self.n_cols = 0;
        self.base_resp_valid = false;
    }
}

/// What the low-rank layer computes: the three responses, or one pressure for right-hand-side
/// coefficients (a, b, c) on (gc, gs, coupling), into `x`.
#[derive(Clone, Copy)]
enum LowRankTarget {
    Responses,
    Pressure([f64; 3]),
}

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

#[derive(Default)]
struct LoopStats {
    factorisations: u64,
    factorised_rows: u64,
    solves: u64,
    set_changes: u64,
    converged: bool,
    /// Σ over cavitated nodes of (K̂ P)ᵢ (full row, Dirichlet columns included), for Eq. 12.
    sum_kp_cav: f64,
}

/// Sums over the nodes for one factor and cavitated set, with which a call that keeps the set
/// gets its force, power and velocity Jacobian without touching the nodes: with the set held the
/// pressure x = Σₖ coefₖ respₖ is linear in the right-hand side's coefficients (a, b, c).
#[derive(Debug, Clone, Copy, Default)]
struct HeldSums {
    /// Σ_free respₖ,ᵢ gcᵢ (row 0) and Σ_free respₖ,ᵢ gsᵢ (row 1), k = shapes gc, gs, coupling.
    free_resp_g: [[f64; 3]; 2],
    /// Σ_cav (K̂ respₖ)ᵢ.
    cav_k_resp: [f64; 3],
    /// Σ_cav of the open-end coupling Σ_D K̂_{i,D}.
    cav_coupling: f64,
    /// Σ_free (gc, gs) and Σ over all free-or-cavitated nodes (gc, gs).
    free_g: [f64; 2],
    all_g: [f64; 2],
    cav_area: f64,
}

/// What a call gets from the held set: the sums of [`Workspace::evaluate`]'s node loop.
struct NodeSums {
    /// Σ uᵢ gcᵢ and Σ uᵢ gsᵢ with u = P − P_a (−P_a at cavitated nodes).
    ug: [f64; 2],
    /// Σ_free uᵢ (va gcᵢ + vb gsᵢ).
    work: f64,
    /// Σ_cav (K̂ P)ᵢ.
    sum_kp_cav: f64,
    cav_area: f64,
}

/// (K̂_ff v)ᵢ with the unmodified matrix.
fn row_times(md: &MeshData, asm: &[f64], v: &[f64], i: usize) -> f64 {
    let (lo, hi) = (md.row_ptr[i], md.row_ptr[i + 1]);
    md.col[lo..hi].iter().zip(&md.band_pos[lo..hi]).map(|(&j, &pos)| asm[pos] * v[j]).sum()
}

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
    fn new(md: &MeshData) -> Self {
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

    /// K̂ = Σₑ (Hₑ³/12) Sₑ with H = h/c = 1 + ε cos θ'_c at the element centroid.
    fn assemble(&mut self, md: &MeshData, eps_film: f64) {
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
    /// groups of four, which keeps the loops short, regular and vectorised. Against the
    /// left-looking inner-product form it replaced: 48.3 → 43.6 µs a re-factorisation with a
    /// third of the film cavitated, 77 → 65 µs uncavitated (`cargo bench --bench sfd`;
    /// the kernel alone, on a plain band, takes half the time).
    fn factor_from(&mut self, md: &MeshData, k0: usize) -> bool {
        self.factor_begin(md, k0);
        self.factor_columns(md, k0, md.nf).is_some()
    }

    /// The first part of [`Workspace::factor_from`]: rows `k0..` from the assembled band,
    /// cavitated rows and columns masked to identity, and the columns before `k0` applied to them.
    fn factor_begin(&mut self, md: &MeshData, k0: usize) {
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
    fn factor_columns(&mut self, md: &MeshData, j0: usize, j_stop: usize) -> Option<usize> {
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
    fn solve_in_place(&mut self, md: &MeshData) {
        self.solve_in_place_from(md, 0);
    }

    /// [`Workspace::solve_in_place`] for an x that is 0 before row `first`: the forward sweep
    /// starts there (the rows before it would compute +0 from +0, so the bits are the same).
    fn solve_in_place_from(&mut self, md: &MeshData, first: usize) {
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
    fn refactor(&mut self, md: &MeshData, k0: usize) -> Option<usize> {
        let nf = md.nf;
        let first_diff = (0..nf).find(|&i| self.cav[i] != self.fcav[i]).unwrap_or(nf);
        let k0 = k0.min(first_diff);
        self.fcav.copy_from_slice(&self.cav);
        self.lr.reset();
        self.factor_from(md, k0).then_some(nf - k0)
    }

    /// Fills `resp` for the current factor and set: the factor's own responses (three banded
    /// solves, once per factor), corrected by the low-rank layer if the set differs from the
    /// factor's (one solve per column not held yet). Returns the solves made; None if the
    /// capacitance system failed (then nothing is valid and the caller re-factorises).
    fn compute_responses(&mut self, md: &MeshData) -> Option<u64> {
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
    fn base_response(&mut self, md: &MeshData, shape: usize) {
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

    /// Recomputes `lr.delta` from the current set; false if the set is too far from the
    /// factor's for the low-rank layer (too many nodes, or too many new columns).
    fn update_delta(&mut self, md: &MeshData) -> bool {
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
        // every held column, and a set that toggles between two states then pays it on every
        // toggle (a cost model that weighed one set change alone did: 91.6 µs a call in the sfd
        // bench's toggle against 31.2 µs without it, and the rig's adaptive drop p99 271-278
        // against 227 µs).
        lr.n_cols + new_cols <= LR_COLUMNS
    }

    /// The responses (or one pressure) for the current set from the factor's (see [`LowRank`]);
    /// the solves made. The factor's responses must be valid.
    fn low_rank(&mut self, md: &MeshData, target: LowRankTarget) -> Option<u64> {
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
    /// (3.2 → 0.5 µs a call at 32 × 10, `cargo bench --bench sfd`). None: a factorisation is
    /// pending, the responses are stale, or the set would change — the caller takes the full
    /// path.
    fn held_set_force(&self, md: &MeshData, coef: [f64; 3], va: f64, vb: f64, p_a: f64) -> Option<NodeSums> {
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
    fn solve_cavitation(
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

// ---------------------------------------------------------------------------------------------
// Public damper

/// Journal state resolved into the mesh frame.
struct Kinematics {
    e_m: f64,
    eps: f64,
    /// Eccentricity direction ψ (min film); mesh frame angle φ = ψ + π (max film).
    cos_psi: f64,
    sin_psi: f64,
    /// Velocity components along the max-film direction and its normal (mesh axes).
    va: f64,
    vb: f64,
}

impl Kinematics {
    fn new(c: f64, x: f64, y: f64, vx: f64, vy: f64) -> Self {
        let e = planar_norm(x, y);
        let (cos_psi, sin_psi) = if e > 1e-12 * c { (x / e, y / e) } else { (1.0, 0.0) };
        let (cphi, sphi) = (-cos_psi, -sin_psi);
        Self { e_m: e, eps: e / c, cos_psi, sin_psi, va: vx * cphi + vy * sphi, vb: -vx * sphi + vy * cphi }
    }
}

/// A factor for the next eccentricity level, built ahead of need a few rows per
/// [`FeSfd::prepare`] call.
struct Prepared {
    ws: Workspace,
    /// The level it is for; None: nothing under way.
    level: Option<i64>,
    /// Next column to factorise (nf: the factor is complete).
    next_col: usize,
    /// The factor's own responses done (three shapes).
    shapes_done: usize,
}

/// Builds the factor for one level from scratch: the matrix at `eps`, the set in `ws.cav`, the
/// factor's three responses. The same operations as a prepared factor built a slice at a time
/// (`factor_columns` never splits a pair of columns), so either gives the same bits.
fn build_level(ws: &mut Workspace, md: &MeshData, eps: f64) -> bool {
    begin_level(ws, md, eps);
    if ws.factor_columns(md, 0, md.nf).is_none() {
        return false;
    }
    for shape in 0..3 {
        ws.base_response(md, shape);
    }
    ws.lr.base_resp_valid = true;
    true
}

/// The start of [`build_level`], which a prepared factor built a slice at a time shares: the
/// matrix at `eps`, the factor's set from `ws.cav`, the rows initialised.
fn begin_level(ws: &mut Workspace, md: &MeshData, eps: f64) {
    ws.assemble(md, eps);
    ws.pending_from = None;
    ws.fcav.copy_from_slice(&ws.cav);
    ws.lr.reset();
    ws.factor_begin(md, 0);
}

/// What the caller and the preparing thread share: the latest request and the thread's
/// workspace. Requests are numbered; the caller consumes one by taking its result, waiting while
/// the thread works on it, or building it itself if the thread has not started it.
struct JobSlot {
    /// Number of the latest request (0: none yet) and whether it is still wanted.
    req_gen: u64,
    req_active: bool,
    req_level: i64,
    req_eps: f64,
    /// The cavitated set of the latest request.
    req_cav: Vec<bool>,
    /// The request the thread is building (0: none) and the last one it finished.
    running_gen: u64,
    done_gen: u64,
    done_ok: bool,
    /// The thread's workspace (None while it builds in it); after a finished request, its factor.
    ws: Option<Box<Workspace>>,
    shutdown: bool,
}

struct Worker {
    slot: Arc<(Mutex<JobSlot>, Condvar)>,
}

/// The work of a preparing thread, for whoever runs the damper to run on a thread of its own
/// ([`FeSfd::prepare_worker`]): it builds each requested factor until the damper is dropped or
/// [`PrepareStop::stop`] is called. The damper itself starts no thread.
pub struct PrepareWorker {
    slot: Arc<(Mutex<JobSlot>, Condvar)>,
    md: Arc<MeshData>,
}

impl PrepareWorker {
    /// Builds requested factors until stopped; returns then.
    pub fn run(self) {
        worker_loop(self.slot, self.md)
    }

    /// A handle that ends [`PrepareWorker::run`].
    pub fn stopper(&self) -> PrepareStop {
        PrepareStop(Arc::clone(&self.slot))
    }
}

/// Ends a [`PrepareWorker`]'s run (the damper's drop does too).
pub struct PrepareStop(Arc<(Mutex<JobSlot>, Condvar)>);

impl PrepareStop {
    pub fn stop(&self) {
        lock(&self.0 .0).shutdown = true;
        self.0 .1.notify_all();
    }
}

fn lock(m: &Mutex<JobSlot>) -> MutexGuard<'_, JobSlot> {
    // A panic on the other side leaves the slot consistent (every write is a plain store).
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn worker_loop(slot: Arc<(Mutex<JobSlot>, Condvar)>, md: Arc<MeshData>) {
    let (m, cv) = &*slot;
    let mut g = lock(m);
    loop {
        if g.shutdown {
            return;
        }
        let wanted = g.req_active && g.req_gen > g.done_gen && g.running_gen != g.req_gen && g.ws.is_some();
        if !wanted {
            g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
            continue;
        }
        let gen = g.req_gen;
        let eps = g.req_eps;
        let Some(mut ws) = g.ws.take() else { continue };
        ws.cav.copy_from_slice(&g.req_cav);
        g.running_gen = gen;
        drop(g);
        // A panic here must not leave the caller waiting for this job: it finishes as failed
        // (the caller then factorises in the call), and the workspace is rebuilt whole next time.
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| build_level(&mut ws, &md, eps)))
            .unwrap_or(false);
        g = lock(m);
        g.ws = Some(ws);
        g.running_gen = 0;
        g.done_gen = gen;
        g.done_ok = ok;
        cv.notify_all();
    }
}

/// Finite-element squeeze-film damper with cached factorisation and warm-started cavitation.
pub struct FeSfd {
    geom: SfdGeometry,
    opts: FeSfdOptions,
    md: Arc<MeshData>,
    cached: Workspace,
    fresh: Workspace,
    /// Absolute nodal pressures of the last call, natural layout station · (n_axial+1) + j.
    p_nodes: Vec<f64>,
    /// Set when the last call kept its set and skipped the nodes: the right-hand-side
    /// coefficients from which [`FeSfd::nodal_pressures_pa`] builds `p_nodes` out of the held
    /// responses.
    p_pending: Option<[f64; 3]>,
    last_cos_phi: f64,
    last_sin_phi: f64,
    /// |e| of the last call, which `prepare` reads for the direction of motion.
    last_e_m: f64,
    /// Level of the cached matrix (EccentricityChange: its |e| is level · fraction · c).
    level: i64,
    /// Whether `prepare` has been called: from then on a matrix update also requests the next
    /// level at once.
    preparing: bool,
    prepared: Prepared,
    /// The slot shared with a thread that builds the prepared factors instead (see
    /// [`FeSfd::prepare_worker`]).
    worker: Option<Worker>,
    counters: SfdCounters,
}

impl Drop for FeSfd {
    fn drop(&mut self) {
        if let Some(w) = self.worker.take() {
            PrepareStop(w.slot).stop();
        }
    }
}

impl FeSfd {
    /// Damper with the paper's defaults except the mesh and refactor fraction given.
    pub fn new(geom: SfdGeometry, mesh: Mesh, refactor_fraction: f64) -> Result<Self, SfdError> {
        Self::with_options(geom, FeSfdOptions { mesh, refactor_fraction, ..FeSfdOptions::default() })
    }

    pub fn with_options(geom: SfdGeometry, opts: FeSfdOptions) -> Result<Self, SfdError> {
        geom.validate()?;
        let Mesh { n_circ, n_axial } = opts.mesh;
        if n_circ < 4 || n_circ % 2 != 0 || n_axial < 1 || n_circ.saturating_mul(n_axial) > 4_000_000 {
            return Err(SfdError::InvalidMesh { n_circ, n_axial });
        }
        if !(opts.refactor_fraction.is_finite() && opts.refactor_fraction >= 0.0) {
            return Err(SfdError::InvalidRefactorFraction(opts.refactor_fraction));
        }
        if opts.max_cavitation_iterations < 1 {
            return Err(SfdError::InvalidIterationLimit);
        }
        let md = Arc::new(MeshData::new(&geom, opts.mesh));
        let cached = Workspace::new(&md);
        let fresh = Workspace::new(&md);
        let prepared = Prepared { ws: Workspace::new(&md), level: None, next_col: 0, shapes_done: 0 };
        let p_nodes = vec![geom.supply_pressure_pa; n_circ * (n_axial + 1)];
        Ok(Self {
            geom,
            opts,
            md,
            cached,
            fresh,
            p_nodes,
            p_pending: None,
            last_cos_phi: -1.0,
            last_sin_phi: 0.0,
            last_e_m: 0.0,
            level: 0,
            preparing: false,
            prepared,
            worker: None,
            counters: SfdCounters::default(),
        })
    }

    pub fn geometry(&self) -> &SfdGeometry {
        &self.geom
    }

    pub fn options(&self) -> &FeSfdOptions {
        &self.opts
    }

    /// Half-bandwidth of the banded system (2 · n_axial + 1).
    pub fn half_bandwidth(&self) -> usize {
        self.md.b
    }

    /// Number of unknowns n_circ · n_axial.
    pub fn unknowns(&self) -> usize {
        self.md.nf
    }

    pub fn counters(&self) -> SfdCounters {
        self.counters
    }

    pub fn reset_counters(&mut self) {
        self.counters = SfdCounters::default();
    }

    /// Drop the cached matrix and cavitated set; the next `force` starts cold.
    pub fn invalidate_cache(&mut self) {
        self.cached.has_matrix = false;
        self.cached.cav.fill(false);
        self.cached.pending_from = None;
        self.prepared.level = None;
        if let Some(w) = &self.worker {
            lock(&w.slot.0).req_active = false;
        }
    }

    /// Absolute nodal pressures (Pa) of the most recent `force`/`force_fresh` call, half-film,
    /// index `station · (n_axial + 1) + j`; station i sits at mesh angle θ' = 2πi/n_circ from the
    /// max-film line, j = 0 is the open end, j = n_axial the mid-plane.
    pub fn nodal_pressures_pa(&mut self) -> &[f64] {
        if let Some(coef) = self.p_pending.take() {
            let (nf, ws) = (self.md.nf, &mut self.cached);
            for i in 0..nf {
                ws.x[i] = coef[0] * ws.resp[i] + coef[1] * ws.resp[nf + i] + coef[2] * ws.resp[2 * nf + i];
            }
            fill_nodal_pressures(&self.md, self.geom.supply_pressure_pa, &ws.cav, &ws.x, &mut self.p_nodes);
        }
        &self.p_nodes
    }

    /// Fixed-frame angle θ (rad) of mesh station `station` in the most recent call.
    pub fn station_angle_rad(&self, station: usize) -> f64 {
        let phi = self.last_sin_phi.atan2(self.last_cos_phi);
        phi + 2.0 * PI * station as f64 / self.md.n_circ as f64
    }

    /// Re-assemble and fully re-factorise the cached matrix at (x, y) now (keeps the cavitated
    /// set). `force` does this by itself under the refactor rule; exposed for warm-up and timing.
    pub fn update_matrix(&mut self, x_m: f64, y_m: f64) -> bool {
        let eps = (planar_norm(x_m, y_m) / self.geom.clearance_m).min(MAX_FILM_ECCENTRICITY_RATIO);
        self.cached.assemble(&self.md, eps);
        self.cached.ref_x_m = x_m;
        self.cached.ref_y_m = y_m;
        self.cached.ref_e_m = planar_norm(x_m, y_m);
        self.counters.matrix_updates += 1;
        let nf = self.md.nf;
        self.cached.pending_from = None;
        let ok = self.cached.refactor(&self.md, 0).is_some();
        self.counters.factorisations += 1;
        self.counters.factorised_rows += nf as u64;
        if !ok {
            self.cached.has_matrix = false;
        }
        ok
    }

    /// Under [`RefactorCriterion::EccentricityChange`] the matrix is assembled at a level of |e|,
    /// a whole number of steps `fraction · c` (the level nearest |e| when an update falls due;
    /// the update still falls due when |e| is more than one step from the held level, so the
    /// matrix is never staler than under the plain rule). Levels are what lets [`FeSfd::prepare`]
    /// know the next matrix before it is needed. None under the other criteria.
    fn level_of(&self, e_m: f64) -> Option<i64> {
        let step = self.opts.refactor_fraction * self.geom.clearance_m;
        (self.opts.refactor_criterion == RefactorCriterion::EccentricityChange && step > 0.0)
            .then(|| (e_m / step).round() as i64)
    }

    fn level_e_m(&self, level: i64) -> f64 {
        level as f64 * self.opts.refactor_fraction * self.geom.clearance_m
    }

    /// Work between calls (a real-time loop's spare time, at a tick's end): builds the factor for
    /// the next level of |e| in the direction the journal last moved, with the current cavitated
    /// set, `budget_rows` rows of factorisation per call (a solve of the factor's responses
    /// counts as `4 nf / b` rows: 2 b nf multiply-adds against ≈ b²/2 a row). The matrix update
    /// that reaches that level then takes it instead of factorising inside the call; the set as
    /// it is by then is reached through the low-rank layer ([`LowRank`]). Deterministic: the same
    /// calls give the same factor, whenever they are made. A no-op without levels (the criterion
    /// is not [`RefactorCriterion::EccentricityChange`]), under [`CavitationRule::ClipNegative`],
    /// or before the first call.
    ///
    /// With [`FeSfd::prepare_worker`] running, its thread builds the factor whole and the budget
    /// only has to be non-zero; the factor is the same either way, and so is every force.
    pub fn prepare(&mut self, budget_rows: usize) {
        if budget_rows == 0
            || self.opts.cavitation_rule != CavitationRule::Complementarity
            || self.level_of(0.0).is_none()
        {
            return;
        }
        self.preparing = true;
        self.prepare_next(budget_rows);
    }

    /// The next level in the direction of motion, requested (or started) if it is not yet, then
    /// `budget_rows` rows of its factor (0: only the request).
    fn prepare_next(&mut self, budget_rows: usize) {
        if !self.cached.has_matrix {
            return;
        }
        let held = self.level;
        let target = if self.last_e_m >= self.level_e_m(held) { held + 1 } else { held - 1 };
        if target < 0 || self.level_e_m(target) / self.geom.clearance_m > MAX_FILM_ECCENTRICITY_RATIO {
            return;
        }
        let eps = (self.level_e_m(target) / self.geom.clearance_m).min(MAX_FILM_ECCENTRICITY_RATIO);
        if let Some(w) = &self.worker {
            let (m, cv) = &*w.slot;
            let mut g = lock(m);
            if !(g.req_active && g.req_level == target) {
                g.req_gen += 1;
                g.req_active = true;
                g.req_level = target;
                g.req_eps = eps;
                g.req_cav.copy_from_slice(&self.cached.cav);
                cv.notify_all();
            }
            return;
        }
        let (md, p) = (&self.md, &mut self.prepared);
        if p.level != Some(target) {
            // Start over for this level (a reversal drops the other's work).
            p.ws.cav.copy_from_slice(&self.cached.cav);
            begin_level(&mut p.ws, md, eps);
            p.level = Some(target);
            p.next_col = 0;
            p.shapes_done = 0;
        }
        let mut budget = budget_rows;
        if budget == 0 {
            return;
        }
        if p.next_col < md.nf {
            let stop = (p.next_col + budget).min(md.nf);
            let Some(j) = p.ws.factor_columns(md, p.next_col, stop) else {
                p.level = None;
                return;
            };
            self.counters.prepared_rows += (j - p.next_col) as u64;
            budget = budget.saturating_sub(j - p.next_col);
            p.next_col = j;
        }
        let solve_rows = md.solve_rows();
        while p.next_col >= md.nf && p.shapes_done < 3 && budget > 0 {
            p.ws.base_response(md, p.shapes_done);
            p.shapes_done += 1;
            budget = budget.saturating_sub(solve_rows);
        }
        if p.shapes_done == 3 {
            p.ws.lr.base_resp_valid = true;
        }
    }

    /// The level a prepared factor is (being) built for.
    fn prepared_level(&self) -> Option<i64> {
        match &self.worker {
            Some(w) => {
                let g = lock(&w.slot.0);
                g.req_active.then_some(g.req_level)
            }
            None => self.prepared.level,
        }
    }

    /// Makes the prepared factor the cached one, finishing what `prepare` left; the current set
    /// carries over through the low-rank layer (or re-factorises from its first difference at
    /// the next solve). False if the factor failed (the caller assembles and factorises).
    fn adopt_prepared(&mut self) -> bool {
        if self.worker.is_some() {
            return self.adopt_from_thread();
        }
        let (md, p) = (&self.md, &mut self.prepared);
        p.level = None;
        if p.next_col < md.nf {
            let Some(j) = p.ws.factor_columns(md, p.next_col, md.nf) else {
                return false;
            };
            self.counters.factorisations += 1;
            self.counters.factorised_rows += (j - p.next_col) as u64;
        }
        for shape in p.shapes_done..3 {
            p.ws.base_response(md, shape);
            self.counters.solves += 1;
        }
        p.ws.lr.base_resp_valid = true;
        std::mem::swap(&mut self.cached, &mut p.ws);
        Self::carry_set_over(md, &mut self.cached, &p.ws);
        self.counters.prepared_adoptions += 1;
        true
    }

    /// After a prepared factor became `cached`: the current set (in `old`, the workspace it
    /// replaced) carries over.
    fn carry_set_over(md: &MeshData, cached: &mut Workspace, old: &Workspace) {
        cached.cav.copy_from_slice(&old.cav);
        cached.resp_valid = false;
        cached.has_matrix = true;
        cached.pending_from = if cached.update_delta(md) { None } else { Some(md.nf) };
    }

    /// [`FeSfd::adopt_prepared`] with the thread: the latest request if it is for the level due
    /// (the caller knows it is), taken when finished, waited for while being built, or built here
    /// if the thread has not started it.
    fn adopt_from_thread(&mut self) -> bool {
        let Some(w) = &self.worker else { return false };
        let (m, cv) = &*w.slot;
        let mut g = lock(m);
        g.req_active = false;
        let gen = g.req_gen;
        let mut waited = false;
        loop {
            if g.done_gen == gen {
                let ok = g.done_ok;
                let Some(ws) = g.ws.as_mut() else { return false };
                if ok {
                    std::mem::swap(&mut self.cached, &mut **ws);
                    Self::carry_set_over(&self.md, &mut self.cached, ws);
                    self.counters.prepared_adoptions += 1;
                }
                return ok;
            }
            if g.running_gen == gen {
                if !waited {
                    waited = true;
                    self.counters.prepared_waits += 1;
                }
                g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
                continue;
            }
            break;
        }
        self.counters.prepared_built_here += 1;
        // Not started: build it here, the same way, in the reference workspace.
        self.fresh.cav.copy_from_slice(&g.req_cav);
        let eps = g.req_eps;
        drop(g);
        if !build_level(&mut self.fresh, &self.md, eps) {
            return false;
        }
        self.counters.factorisations += 1;
        self.counters.factorised_rows += self.md.nf as u64;
        self.counters.solves += 3;
        std::mem::swap(&mut self.cached, &mut self.fresh);
        Self::carry_set_over(&self.md, &mut self.cached, &self.fresh);
        self.counters.prepared_adoptions += 1;
        true
    }

    /// Moves [`FeSfd::prepare`]'s work to a worker that the caller runs on a thread of its own,
    /// so that the caller's loop only posts a request (a copy of the set) and later takes the
    /// factor. The forces are the same bits as without the thread: the caller takes the
    /// request's result, waits for it, or builds it itself, always from the same inputs (so a
    /// worker that never runs only costs the caller the build). Only the levels need it: None
    /// under the other criteria, or if a worker was already handed out.
    pub fn prepare_worker(&mut self) -> Option<PrepareWorker> {
        if self.worker.is_some() || self.level_of(0.0).is_none() {
            return None;
        }
        let slot = Arc::new((
            Mutex::new(JobSlot {
                req_gen: 0,
                req_active: false,
                req_level: 0,
                req_eps: 0.0,
                req_cav: vec![false; self.md.nf],
                running_gen: 0,
                done_gen: 0,
                done_ok: false,
                ws: Some(Box::new(Workspace::new(&self.md))),
                shutdown: false,
            }),
            Condvar::new(),
        ));
        let job = PrepareWorker { slot: Arc::clone(&slot), md: Arc::clone(&self.md) };
        self.worker = Some(Worker { slot });
        Some(job)
    }

    fn needs_update(&self, k: &Kinematics, x: f64, y: f64) -> bool {
        let ws = &self.cached;
        if !ws.has_matrix {
            return true;
        }
        let c = self.geom.clearance_m;
        let f = self.opts.refactor_fraction;
        match self.opts.refactor_criterion {
            RefactorCriterion::JournalDisplacement => planar_norm(x - ws.ref_x_m, y - ws.ref_y_m) > f * c,
            RefactorCriterion::EccentricityChange => (k.e_m - ws.ref_e_m).abs() > f * c,
            RefactorCriterion::MinFilmRelative => {
                let h_min = c * (1.0 - (ws.ref_e_m / c).min(MAX_FILM_ECCENTRICITY_RATIO));
                (k.e_m - ws.ref_e_m).abs() > f * h_min
            }
        }
    }

    /// Film force with the paper's economies (cached factorisation, warm-started cavitated set).
    /// Does not allocate. Non-finite input or viscosity ≤ 0 gives NaN outputs and leaves the cache.
    pub fn force(&mut self, x_m: f64, y_m: f64, vx_m_s: f64, vy_m_s: f64, viscosity_pa_s: f64) -> SfdForce {
        let c = self.geom.clearance_m;
        let eps_given = planar_norm(x_m, y_m) / c;
        if ![x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s].iter().all(|v| v.is_finite()) || viscosity_pa_s <= 0.0
        {
            return SfdForce::nan(eps_given);
        }
        self.counters.calls += 1;
        let k = Kinematics::new(c, x_m, y_m, vx_m_s, vy_m_s);
        self.last_e_m = k.e_m;
        if self.needs_update(&k, x_m, y_m) {
            self.counters.matrix_updates += 1;
            let level = self.level_of(k.e_m);
            let e_ref = level.map_or(k.e_m, |l| self.level_e_m(l));
            if !(level.is_some() && level == self.prepared_level() && self.adopt_prepared()) {
                self.cached.assemble(&self.md, (e_ref / c).min(MAX_FILM_ECCENTRICITY_RATIO));
            }
            self.cached.ref_x_m = x_m;
            self.cached.ref_y_m = y_m;
            self.cached.ref_e_m = e_ref;
            self.level = level.unwrap_or(0);
            if self.preparing {
                // The next level at once, not at the tick's end: a fast journal may need it
                // within the same tick.
                self.prepare_next(0);
            }
        }
        if self.opts.cavitation_rule == CavitationRule::ClipNegative {
            // Cold start: un-cavitate everything; only rows from the first released one change.
            if let Some(first) = self.cached.cav.iter().position(|&cv| cv) {
                self.cached.cav.fill(false);
                let p = self.cached.pending_from.map_or(first, |q| q.min(first));
                self.cached.pending_from = Some(p);
            }
        }
        let out = Self::evaluate(
            &self.md,
            &self.geom,
            &self.opts,
            &mut self.cached,
            &mut self.p_nodes,
            &mut self.p_pending,
            &k,
            viscosity_pa_s,
            false,
        );
        match out {
            Some((f, st)) => {
                self.counters.factorisations += st.factorisations;
                self.counters.factorised_rows += st.factorised_rows;
                self.counters.solves += st.solves;
                self.counters.cavitation_iterations += st.set_changes;
                if !st.converged {
                    self.counters.unconverged_calls += 1;
                }
                self.last_cos_phi = -k.cos_psi;
                self.last_sin_phi = -k.sin_psi;
                f
            }
            None => SfdForce::nan(eps_given),
        }
    }

    /// [`FeSfd::force`] and the force's derivative with respect to the journal velocity
    /// ∂(fx, fy)/∂(vx, vy) [N s/m] with the cavitated set held: the Reynolds equation is linear
    /// in ḣ, so each column is a held response to a unit squeeze velocity (no cavitation
    /// passes, no re-factorisation, no solve unless the factor or set changed). It is the exact
    /// derivative wherever a small velocity change leaves the cavitated set alone.
    pub fn force_and_velocity_jacobian(
        &mut self,
        x_m: f64,
        y_m: f64,
        vx_m_s: f64,
        vy_m_s: f64,
        viscosity_pa_s: f64,
    ) -> (SfdForce, [[f64; 2]; 2]) {
        let f = self.force(x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s);
        if !f.fx_n.is_finite() {
            return (f, [[0.0; 2]; 2]);
        }
        let md = &self.md;
        let ws = &mut self.cached;
        // An unconverged cavitation loop may leave a set change unfactorised.
        for _ in 0..2 {
            if let Some(k0) = ws.pending_from.take() {
                let Some(rows) = ws.refactor(md, k0) else {
                    ws.has_matrix = false;
                    return (f, [[0.0; 2]; 2]);
                };
                self.counters.factorisations += 1;
                self.counters.factorised_rows += rows as u64;
            }
            if ws.resp_valid {
                break;
            }
            match ws.compute_responses(md) {
                Some(n) => self.counters.solves += n,
                // The capacitance system failed: re-factorise for the set (no low-rank layer then).
                None => ws.pending_from = Some(md.nf),
            }
        }
        if !ws.resp_valid {
            return (f, [[0.0; 2]; 2]);
        }
        let c = self.geom.clearance_m;
        let scale = viscosity_pa_s / (c * c * c);
        // Mesh-frame columns: the response to unit va is scale · (K̂⁻¹ gc), to unit vb scale ·
        // (K̂⁻¹ gs) (cavitated entries 0); the force is −2 Σ P gᵢ over the free nodes.
        let g = &ws.sums.free_resp_g;
        let b_ab = [
            [-2.0 * scale * g[0][0], -2.0 * scale * g[0][1]],
            [-2.0 * scale * g[1][0], -2.0 * scale * g[1][1]],
        ];
        // (va, vb) = R (vx, vy) and F_xy = Rᵀ F_ab with R = [[cφ, sφ], [−sφ, cφ]]: B = Rᵀ B_ab R.
        let (cp, sp) = (self.last_cos_phi, self.last_sin_phi);
        (f, frame_jacobian([[cp, sp], [-sp, cp]], b_ab))
    }

    /// Reference evaluation: matrix assembled at the current position, cold cavitated set, full
    /// factorisation, Eq. 12 summed element by element. Ignores and does not touch the cache or
    /// the counters. Does not allocate either (own workspace).
    pub fn force_fresh(
        &mut self,
        x_m: f64,
        y_m: f64,
        vx_m_s: f64,
        vy_m_s: f64,
        viscosity_pa_s: f64,
    ) -> SfdForce {
        let c = self.geom.clearance_m;
        let eps_given = planar_norm(x_m, y_m) / c;
        if ![x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s].iter().all(|v| v.is_finite()) || viscosity_pa_s <= 0.0
        {
            return SfdForce::nan(eps_given);
        }
        let k = Kinematics::new(c, x_m, y_m, vx_m_s, vy_m_s);
        self.fresh.cav.fill(false);
        self.fresh.assemble(&self.md, k.eps.min(MAX_FILM_ECCENTRICITY_RATIO));
        let out = Self::evaluate(
            &self.md,
            &self.geom,
            &self.opts,
            &mut self.fresh,
            &mut self.p_nodes,
            &mut self.p_pending,
            &k,
            viscosity_pa_s,
            true,
        );
        match out {
            Some((f, _)) => {
                self.last_cos_phi = -k.cos_psi;
                self.last_sin_phi = -k.sin_psi;
                f
            }
            None => SfdForce::nan(eps_given),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        md: &MeshData,
        geom: &SfdGeometry,
        opts: &FeSfdOptions,
        ws: &mut Workspace,
        p_nodes: &mut [f64],
        p_pending: &mut Option<[f64; 3]>,
        k: &Kinematics,
        mu: f64,
        reference: bool,
    ) -> Option<(SfdForce, LoopStats)> {
        let nf = md.nf;
        let c = geom.clearance_m;
        let p_a = geom.supply_pressure_pa;
        let scale = mu / (c * c * c);
        let coupling_base = nf * md.w();
        // The cached path combines held responses; the reference path solves directly, and so
        // does the clip-negative rule, which restarts from an empty set (a fresh factor) each call.
        let reuse = !reference && opts.cavitation_rule == CavitationRule::Complementarity;
        let coef = reuse.then_some([scale * k.va, scale * k.vb, -p_a]);
        if let Some(sums) = coef.and_then(|cf| ws.held_set_force(md, cf, k.va, k.vb, p_a)) {
            // The held set still holds: the nodal pressures are built only if asked for.
            *p_pending = coef;
            let st = LoopStats { converged: true, ..LoopStats::default() };
            return Some((Self::film_force(md, k, p_a, scale, &sums, None), st));
        }
        *p_pending = None;
        // K̂ P = (μ/c³) f − P_a Σ_D K̂_{·,D};  fᵢ = ∫ −ḣ Nᵢ dA = va ∫Nᵢ cos θ' + vb ∫Nᵢ sin θ'.
        for i in 0..nf {
            let f = k.va * md.gc[i] + k.vb * md.gs[i];
            ws.rhs[i] = scale * f - p_a * ws.asm[coupling_base + i];
        }
        let st = ws.solve_cavitation(md, p_a, opts.cavitation_rule, opts.max_cavitation_iterations, coef)?;

        // Forces (Eq. 11, both halves): F = −2 Σ (Pᵢ − P_a) ∫ Nᵢ (cos θ', sin θ') dA; Dirichlet
        // nodes carry P − P_a = 0. Power (Eq. 12) from the converged system, see module docs.
        let mut sums = NodeSums { ug: [0.0; 2], work: 0.0, sum_kp_cav: st.sum_kp_cav, cav_area: 0.0 };
        for i in 0..nf {
            let u = if ws.cav[i] { -p_a } else { ws.x[i] - p_a };
            sums.ug[0] += u * md.gc[i];
            sums.ug[1] += u * md.gs[i];
            if ws.cav[i] {
                sums.cav_area += md.nodal_area[i];
            } else {
                sums.work += u * (k.va * md.gc[i] + k.vb * md.gs[i]);
            }
        }
        fill_nodal_pressures(md, p_a, &ws.cav, &ws.x, p_nodes);
        let literal = reference.then_some(&*p_nodes);
        Some((Self::film_force(md, k, p_a, scale, &sums, literal), st))
    }

    /// The film force and power from the node sums; `literal`: the nodal pressures, for Eq. 12
    /// summed element by element (the reference path) instead of from the solved system.
    fn film_force(
        md: &MeshData,
        k: &Kinematics,
        p_a: f64,
        scale: f64,
        sums: &NodeSums,
        literal: Option<&[f64]>,
    ) -> SfdForce {
        let (fa, fb) = (-2.0 * sums.ug[0], -2.0 * sums.ug[1]);
        let power = match literal {
            Some(p_nodes) => {
                // Literal Eq. 12: (1/6μ) Σₑ hₑ³ |∇P|² Aₑ = 2 (c³/μ) Σₑ (Hₑ³/12) (P−P_a)ᵀ Sₑ (P−P_a).
                let eps = k.eps.min(MAX_FILM_ECCENTRICITY_RATIO);
                let mut sum = 0.0;
                for el in &md.elements {
                    let hh = 1.0 + eps * el.cos_c;
                    let u =
                        [p_nodes[el.nodes[0]] - p_a, p_nodes[el.nodes[1]] - p_a, p_nodes[el.nodes[2]] - p_a];
                    let mut q = 0.0;
                    for (p, &(a, b)) in PAIRS.iter().enumerate() {
                        let t = el.s[p] * u[a] * u[b];
                        q += if a == b { t } else { 2.0 * t };
                    }
                    sum += hh * hh * hh / 12.0 * q;
                }
                2.0 * sum / scale
            }
            // Same quantity from the solved system: (P−P_a)ᵀK̂(P−P_a) = Σ_free (Pᵢ−P_a) gᵢ
            // − P_a Σ_cav (K̂P)ᵢ, because K̂ annihilates constants, free rows satisfy K̂P = g and
            // cavitated nodes sit at P − P_a = −P_a.
            None => 2.0 * (sums.work - p_a * sums.sum_kp_cav / scale),
        };
        let (cphi, sphi) = (-k.cos_psi, -k.sin_psi);
        SfdForce {
            fx_n: fa * cphi - fb * sphi,
            fy_n: fa * sphi + fb * cphi,
            radial_n: -fa,
            tangential_n: -fb,
            power_loss_w: power,
            cavitated_fraction: sums.cav_area / md.half_area,
            eccentricity_ratio: k.eps,
        }
    }
}

/// Rᵀ B R: a velocity Jacobian B of a rotated frame, (v', F') = (R v, R F), in the unrotated one.
pub(crate) fn frame_jacobian(r: [[f64; 2]; 2], b_rot: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let mut b = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            let mut sum = 0.0;
            for k in 0..2 {
                for l in 0..2 {
                    sum += r[k][i] * b_rot[k][l] * r[l][j];
                }
            }
            b[i][j] = sum;
        }
    }
    b
}

/// Absolute nodal pressures in the natural layout from the free-node solution `x`.
fn fill_nodal_pressures(md: &MeshData, p_a: f64, cav: &[bool], x: &[f64], p_nodes: &mut [f64]) {
    p_nodes.fill(p_a);
    for i in 0..md.nf {
        p_nodes[md.node_of_free[i]] = if cav[i] { 0.0 } else { x[i] };
    }
}

// ---------------------------------------------------------------------------------------------
// Closed-form short-bearing reference

/// Which part of the film carries the Ocvirk pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FilmExtent {
    /// Only where ḣ < 0 (dynamic π-film, cavitation at ambient).
    Pi,
    /// Whole circumference (2π-film, no cavitation; pressure relative to the supply).
    Full,
}

/// Sommerfeld angle γ for the film 1 − ε cos θ, continuous and increasing on all of ℝ.
fn sommerfeld_gamma(theta: f64, eps: f64) -> f64 {
    let k = (theta / (2.0 * PI)).round();
    let t = theta - 2.0 * PI * k;
    let q = ((1.0 + eps) / (1.0 - eps)).sqrt();
    2.0 * (q * (0.5 * t).tan()).atan() + 2.0 * PI * k
}

fn short_bearing(
    geom: &SfdGeometry,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    mu: f64,
    extent: FilmExtent,
) -> (f64, f64) {
    let c = geom.clearance_m;
    let e = planar_norm(x, y);
    let eps = e / c;
    if eps.is_nan() || eps >= 1.0 {
        return (f64::NAN, f64::NAN);
    }
    let (cp, sp) = if e > 1e-12 * c { (x / e, y / e) } else { (1.0, 0.0) };
    let vr = vx * cp + vy * sp;
    let vt = -vx * sp + vy * cp;
    if vr == 0.0 && vt == 0.0 {
        return (0.0, 0.0);
    }
    // ∫ p dz over the length = −μ L³ ḣ / h³, force on the journal F = −∫∫ p n R dθ dz, with
    // θ̄ from the eccentricity, h = c(1 − ε cos θ̄), ḣ = −(v_r cos θ̄ + v_t sin θ̄). After the
    // Sommerfeld substitution ∫ cosᵃ sinᵇ/(1−ε cos)³ dθ̄ (a + b = 2) are trig polynomials in γ.
    let be2 = 1.0 - eps * eps;
    let be = be2.sqrt();
    let (g1, g2) = match extent {
        FilmExtent::Pi => {
            let beta = vt.atan2(vr);
            (sommerfeld_gamma(beta - 0.5 * PI, eps), sommerfeld_gamma(beta + 0.5 * PI, eps))
        }
        FilmExtent::Full => (0.0, 2.0 * PI),
    };
    let acc = |g: f64| 0.5 * g + 0.25 * (2.0 * g).sin() + 2.0 * eps * g.sin() + eps * eps * g;
    let acs = |g: f64| 0.5 * g.sin() * g.sin() - eps * g.cos();
    let ass = |g: f64| 0.5 * g - 0.25 * (2.0 * g).sin();
    let i_cc = (acc(g2) - acc(g1)) / (be2 * be2 * be);
    let i_cs = (acs(g2) - acs(g1)) / (be2 * be2);
    let i_ss = (ass(g2) - ass(g1)) / (be2 * be);
    let kk = mu * geom.radius_m * geom.length_m.powi(3) / (c * c * c);
    let fr = -kk * (vr * i_cc + vt * i_cs);
    let ft = -kk * (vr * i_cs + vt * i_ss);
    (fr * cp - ft * sp, fr * sp + ft * cp)
}

/// Short-bearing (Ocvirk) π-film force (fx, fy) in N on the journal: p = (6μḣ/h³)(z² − L²/4)
/// relative to ambient, kept only where ḣ < 0, integrated in closed form. Any motion; ε < 1
/// (NaN otherwise). Reference for the FE film with supply = cavitation pressure.
pub fn short_bearing_pi_film(
    geom: &SfdGeometry,
    x_m: f64,
    y_m: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    viscosity_pa_s: f64,
) -> (f64, f64) {
    short_bearing(geom, x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s, FilmExtent::Pi)
}

/// Short-bearing 2π-film force (fx, fy) in N: the same pressure over the whole film, i.e. no
/// cavitation; the FE film approaches it when the supply pressure exceeds the dynamic suction.
pub fn short_bearing_full_film(
    geom: &SfdGeometry,
    x_m: f64,
    y_m: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    viscosity_pa_s: f64,
) -> (f64, f64) {
    short_bearing(geom, x_m, y_m, vx_m_s, vy_m_s, viscosity_pa_s, FilmExtent::Full)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn triangle_rule_is_degree_five() {
        // ∫ λ1^a λ2^b λ3^c dA = 2A a! b! c! / (a+b+c+2)!
        let fact = |n: u32| (1..=n).map(f64::from).product::<f64>();
        for a in 0..=5u32 {
            for b in 0..=(5 - a) {
                for c in 0..=(5 - a - b) {
                    let exact = 2.0 * fact(a) * fact(b) * fact(c) / fact(a + b + c + 2);
                    let q: f64 = triangle_rule7()
                        .iter()
                        .map(|(l, w)| w * l[0].powi(a as i32) * l[1].powi(b as i32) * l[2].powi(c as i32))
                        .sum();
                    assert!((q - exact).abs() < 1e-14, "{a} {b} {c}: {q} vs {exact}");
                }
            }
        }
    }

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

    /// A journal path that crosses many levels of |e| both ways, with cavitation: the damper
    /// that prepares factors between calls takes most of its matrix updates from them, and gives
    /// the forces of the one that does not to round-off, the same bits on a second run.
    #[test]
    fn prepared_factors_are_adopted_and_change_only_round_off() {
        let geom = SfdGeometry::paper_table2();
        let c = geom.clearance_m;
        let opts = FeSfdOptions {
            refactor_fraction: 0.01,
            refactor_criterion: RefactorCriterion::EccentricityChange,
            ..FeSfdOptions::default()
        };
        let run = |budget: usize| {
            let mut fe = FeSfd::with_options(geom, opts).unwrap();
            let mut out = Vec::new();
            for n in 0..3000 {
                let t = n as f64 * 2e-5;
                // Whirl at 300 Hz with |e| swinging between 0.15 c and 0.75 c at 20 Hz.
                let (w, r) = (2.0 * PI * 300.0, c * (0.45 + 0.3 * (2.0 * PI * 20.0 * t).sin()));
                let rdot = c * 0.3 * 2.0 * PI * 20.0 * (2.0 * PI * 20.0 * t).cos();
                let (cs, sn) = ((w * t).cos(), (w * t).sin());
                let (x, y) = (r * cs, r * sn);
                let (vx, vy) = (rdot * cs - r * w * sn, rdot * sn + r * w * cs);
                let f = fe.force(x, y, vx, vy, 0.0305);
                out.push((f.fx_n, f.fy_n, f.power_loss_w));
                fe.prepare(budget);
            }
            (out, fe.counters())
        };
        let (plain, kp) = run(0);
        let (prep, kq) = run(96);
        assert_eq!(kp.prepared_adoptions, 0);
        assert_eq!(kq.matrix_updates, kp.matrix_updates, "the levels do not depend on preparing");
        assert!(kp.matrix_updates > 100, "{kp:?}");
        assert!(kq.prepared_adoptions * 10 > kq.matrix_updates * 8, "most updates prepared: {kq:?}");
        assert!(kq.factorised_rows * 3 < kp.factorised_rows, "{kq:?} against {kp:?}");
        let top = plain.iter().fold(0.0f64, |m, f| m.max(f.0.hypot(f.1)));
        for (n, (a, b)) in plain.iter().zip(&prep).enumerate() {
            assert!(
                (a.0 - b.0).abs() < 1e-8 * top && (a.1 - b.1).abs() < 1e-8 * top,
                "call {n}: {a:?} {b:?}"
            );
            assert!((a.2 - b.2).abs() < 1e-7 * a.2.abs().max(1.0), "call {n}: {a:?} {b:?}");
        }
        assert_eq!(run(96).0, prep, "preparing is deterministic");
    }

    #[test]
    fn bandwidth_is_two_axial_plus_one() {
        let geom = SfdGeometry::paper_table2();
        let md = MeshData::new(&geom, Mesh { n_circ: 32, n_axial: 10 });
        assert_eq!(md.b, 21);
        assert_eq!(md.elements.len(), 640);
    }
}
