//! The damper's geometry and mesh divisions, and the mesh data that does not depend on the
//! journal state: the half-film's linear triangles (element stiffness for unit h³/12 and where
//! each entry is assembled), the zig-zag numbering of the free nodes, the load and force vectors
//! ∫ Nᵢ (cos θ', sin θ') dA (seven-point rule), the lumped nodal areas and the sparse rows of K̂_ff.

use super::SfdError;
use crate::model::planar_norm;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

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
    /// Table 2 of the paper: R = 2.5 cm (its "radius of journal 5 cm" read as the diameter; the
    /// reasoning is at `sfd.journal_radius_m` in `config/rig.toml`), L = 2.5 cm, c = 0.127 mm,
    /// P_a = 0.2 MPa.
    pub fn paper_table2() -> Self {
        Self { radius_m: 0.025, length_m: 0.025, clearance_m: 0.127e-3, supply_pressure_pa: 0.2e6 }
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

/// Lower-triangle local pairs of a 3-node element, in the order of `Element::s` and `target`.
pub(super) const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 0), (2, 0), (2, 1)];

pub(super) struct Element {
    /// Natural node ids (station · (n_axial + 1) + axial index).
    pub(super) nodes: [usize; 3],
    /// cos θ' at the centroid, where h = c (1 + ε cos θ') is evaluated (fixed in the mesh frame).
    pub(super) cos_c: f64,
    /// A ∇Nₖ·∇Nₗ for `PAIRS` (the element stiffness for unit h³/12).
    pub(super) s: [f64; 6],
    /// Where each pair is summed in the assembly buffer: band entry, open-end coupling, or dump.
    pub(super) target: [usize; 6],
}

pub(super) struct MeshData {
    pub(super) n_circ: usize,
    /// Unknowns: all nodes off the open end (axial index 1..=n_axial).
    pub(super) nf: usize,
    /// Half-bandwidth.
    pub(super) b: usize,
    pub(super) elements: Vec<Element>,
    /// Free index → natural node id.
    pub(super) node_of_free: Vec<usize>,
    /// ∫ Nᵢ cos θ' dA and ∫ Nᵢ sin θ' dA over the half-film, free numbering.
    pub(super) gc: Vec<f64>,
    pub(super) gs: Vec<f64>,
    /// Lumped nodal areas, free numbering, and the half-film area.
    pub(super) nodal_area: Vec<f64>,
    pub(super) half_area: f64,
    /// Sparse rows of K̂_ff (structural neighbours only, ~7 per row instead of the 2b + 1 band
    /// entries) for the reaction test: row i spans `row_ptr[i]..row_ptr[i+1]` of `col` and
    /// `band_pos` (where the value sits in the assembled lower band).
    pub(super) row_ptr: Vec<usize>,
    pub(super) col: Vec<usize>,
    pub(super) band_pos: Vec<usize>,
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
    pub(super) fn new(geom: &SfdGeometry, mesh: Mesh) -> Self {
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

    pub(super) fn w(&self) -> usize {
        self.b + 1
    }

    /// A banded solve's cost in rows of factorisation: 2 b nf multiply-adds against ≈ b²/2 a row.
    pub(super) fn solve_rows(&self) -> usize {
        (4 * self.nf).div_ceil(self.b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn bandwidth_is_two_axial_plus_one() {
        let geom = SfdGeometry::paper_table2();
        let md = MeshData::new(&geom, Mesh { n_circ: 32, n_axial: 10 });
        assert_eq!(md.b, 21);
        assert_eq!(md.elements.len(), 640);
    }
}
