//! One evaluation of the film: the journal state in the mesh frame, the right-hand side, the
//! held set or the cavitation solve, and the force (Eq. 11) and power loss (Eq. 12) from the sums
//! over the nodes.

use super::cavitation::LoopStats;
use super::mesh::{MeshData, PAIRS};
use super::responses::NodeSums;
use super::workspace::Workspace;
use super::{CavitationRule, FeSfd, FeSfdOptions, SfdForce, SfdGeometry, MAX_FILM_ECCENTRICITY_RATIO};
use crate::model::planar_norm;

/// Journal state resolved into the mesh frame.
pub(super) struct Kinematics {
    pub(super) e_m: f64,
    pub(super) eps: f64,
    /// Eccentricity direction ψ (min film); mesh frame angle φ = ψ + π (max film).
    pub(super) cos_psi: f64,
    pub(super) sin_psi: f64,
    /// Velocity components along the max-film direction and its normal (mesh axes).
    pub(super) va: f64,
    pub(super) vb: f64,
}

impl Kinematics {
    pub(super) fn new(c: f64, x: f64, y: f64, vx: f64, vy: f64) -> Self {
        let e = planar_norm(x, y);
        let (cos_psi, sin_psi) = if e > 1e-12 * c { (x / e, y / e) } else { (1.0, 0.0) };
        let (cphi, sphi) = (-cos_psi, -sin_psi);
        Self { e_m: e, eps: e / c, cos_psi, sin_psi, va: vx * cphi + vy * sphi, vb: -vx * sphi + vy * cphi }
    }
}

impl FeSfd {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn evaluate(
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

/// Absolute nodal pressures in the natural layout from the free-node solution `x`.
pub(super) fn fill_nodal_pressures(md: &MeshData, p_a: f64, cav: &[bool], x: &[f64], p_nodes: &mut [f64]) {
    p_nodes.fill(p_a);
    for i in 0..md.nf {
        p_nodes[md.node_of_free[i]] = if cav[i] { 0.0 } else { x[i] };
    }
}
