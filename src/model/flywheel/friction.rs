//! Friction at the three frictional contacts (the two radial rotor/inner-race contacts and the
//! axial shoulder): the acceleration increments of a friction force, the relative tangential
//! acceleration the rolling (stick) forces must cancel, the small linear solve for those forces,
//! and the decision between rolling and slip where a contact closes or its slip reverses.

use super::{ix, FlywheelModel, Modes, N};
use crate::model::contact::Friction;

/// Indices of the three frictional contacts in the stick solve.
pub(crate) const FRICTION_TOP: usize = 0;
pub(crate) const FRICTION_BOTTOM: usize = 1;
pub(crate) const FRICTION_AXIAL: usize = 2;

impl FlywheelModel {
    /// Adds the acceleration increments of a friction force `f` at contact `k` to `a`
    /// (indexed like the coordinates). Radial: `−f t` on the rotor at the catcher plane and
    /// `+f t` on the inner race, torques `−R_r f` and `+R_b f`. Axial: torques `∓ R_a f`.
    #[inline]
    pub(super) fn add_friction(&self, k: usize, f: f64, a: &mut [f64]) {
        let r = &self.p.rotor;
        let cb = &self.p.catcher;
        let i_sys = r.system_polar_moi_kg_m2;
        let i_b = self.race_moi_kg_m2;
        if k == FRICTION_AXIAL {
            let ra = self.p.contact.axial_friction_radius_m;
            a[ix::PHR] -= f * ra / i_sys;
            a[ix::SPIN[1]] += f * ra / i_b;
            return;
        }
        let g = &self.geom[k];
        let (fx, fy) = (-f * g.t[0], -f * g.t[1]);
        a[ix::XR] += fx / r.mass_kg;
        a[ix::YR] += fy / r.mass_kg;
        // Moments of a force (fx, fy) applied at axial offset z: M_x = −z f_y, M_y = z f_x.
        a[ix::TXR] += -g.z * fy / r.transverse_moi_kg_m2;
        a[ix::TYR] += g.z * fx / r.transverse_moi_kg_m2;
        a[ix::PHR] -= r.journal_radius_m * f / i_sys;
        let ii = ix::INNER[k];
        a[ii] += f * g.t[0] / cb.inner_race_mass_kg;
        a[ii + 1] += f * g.t[1] / cb.inner_race_mass_kg;
        a[ix::SPIN[k]] += cb.bore_radius_m * f / i_b;
    }

    /// The part of contact k's relative tangential acceleration that is linear in the
    /// accelerations `a`.
    #[inline]
    pub(super) fn rel_accel_linear(&self, k: usize, a: &[f64]) -> f64 {
        let r = &self.p.rotor;
        if k == FRICTION_AXIAL {
            return self.p.contact.axial_friction_radius_m * (a[ix::PHR] - a[ix::SPIN[1]]);
        }
        let g = &self.geom[k];
        let ii = ix::INNER[k];
        let ax = a[ix::XR] + g.z * a[ix::TYR] - a[ii];
        let ay = a[ix::YR] - g.z * a[ix::TXR] - a[ii + 1];
        g.t[0] * ax + g.t[1] * ay + r.journal_radius_m * a[ix::PHR]
            - self.p.catcher.bore_radius_m * a[ix::SPIN[k]]
    }

    /// The velocity-dependent part of contact k's relative tangential acceleration:
    /// d/dt (t·Δv) = ṫ·Δv + t·Δa with ṫ = −α̇ n and α̇ = (t·Δv)/δ.
    #[inline]
    pub(super) fn rel_accel_velocity_term(&self, k: usize) -> f64 {
        if k == FRICTION_AXIAL {
            return 0.0;
        }
        let g = &self.geom[k];
        if g.delta <= 0.0 {
            return 0.0;
        }
        let tv = g.t[0] * g.dv[0] + g.t[1] * g.dv[1];
        let nv = g.n[0] * g.dv[0] + g.n[1] * g.dv[1];
        -tv * nv / g.delta
    }

    /// Decides the friction state of contact k at a point where it starts touching or where its
    /// relative velocity just crossed zero: rolling if the rolling force fits within μs F_n,
    /// otherwise slip in the direction the rolling force would have opposed.
    pub(crate) fn settle_friction(
        &mut self,
        t: f64,
        y: &[f64; N],
        modes: &mut Modes,
        k: usize,
        try_stick: bool,
    ) {
        let set = |m: &mut Modes, f: Friction| match k {
            FRICTION_TOP | FRICTION_BOTTOM => m.radial_friction[k] = f,
            _ => m.axial_friction = f,
        };
        let v_rel = match k {
            FRICTION_AXIAL => self.diag.axial.relative_velocity_m_s,
            _ => self.diag.catcher[k].relative_velocity_m_s,
        };
        if !try_stick {
            set(modes, Friction::slip_for(v_rel));
            return;
        }
        set(modes, Friction::Stick);
        let mut dy = [0.0; N];
        self.eval(t, y, modes, &mut dy);
        let (f_t, f_n) = match k {
            FRICTION_AXIAL => (self.diag.axial.friction_force_n, self.diag.axial.force_n),
            _ => (self.diag.catcher[k].friction_force_n, self.diag.catcher[k].normal_force_n),
        };
        if f_t.abs() > self.p.contact.mu_static * f_n {
            set(modes, Friction::slip_for(f_t));
        }
    }
}

/// Solves the n×n (n ≤ 3) system in place by Gaussian elimination with partial pivoting.
pub(super) fn solve_small(a: &mut [[f64; 3]; 3], b: &mut [f64; 3], n: usize) -> [f64; 3] {
    for c in 0..n {
        let mut piv = c;
        for r in c + 1..n {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 3];
    for c in (0..n).rev() {
        let mut s = b[c];
        for k in c + 1..n {
            s -= a[c][k] * x[k];
        }
        x[c] = s / a[c][c];
    }
    x
}
