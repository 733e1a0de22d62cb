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
//!
//! [`LowRank`]: workspace::LowRank

mod cavitation;
mod evaluate;
mod factor;
mod low_rank;
mod mesh;
mod prepare;
mod responses;
mod short_bearing;
mod workspace;

pub use mesh::{eccentricity_ratio, Mesh, SfdGeometry};
pub use prepare::{PrepareStop, PrepareWorker};
pub use short_bearing::{
    ocvirk_force, short_bearing_full_film, short_bearing_pi_film, FilmExtent, OcvirkForce,
};

use crate::model::planar_norm;
use evaluate::{fill_nodal_pressures, Kinematics};
use mesh::MeshData;
use prepare::{lock, JobSlot, Prepared, Worker};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::{Arc, Condvar, Mutex};
use thiserror::Error;
use workspace::Workspace;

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
#[serde(rename_all = "snake_case")]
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
    /// Level of the cached matrix (its |e| is `level_e_m(level)`).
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

    /// Work between calls (a real-time loop's spare time, at a tick's end): builds the factor for
    /// the next level of |e| in the direction the journal last moved, with the current cavitated
    /// set, `budget_rows` rows of factorisation per call (a solve of the factor's responses
    /// counts as `4 nf / b` rows: 2 b nf multiply-adds against ≈ b²/2 a row). The matrix update
    /// that reaches that level then takes it instead of factorising inside the call; the set as
    /// it is by then is reached through the low-rank layer ([`LowRank`]). Deterministic: the same
    /// calls give the same factor, whenever they are made. A no-op without levels (the criterion
    /// is the paper's [`RefactorCriterion::JournalDisplacement`]), under [`CavitationRule::ClipNegative`],
    /// or before the first call.
    ///
    /// With [`FeSfd::prepare_worker`] running, its thread builds the factor whole and the budget
    /// only has to be non-zero; the factor is the same either way, and so is every force.
    ///
    /// [`LowRank`]: workspace::LowRank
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
