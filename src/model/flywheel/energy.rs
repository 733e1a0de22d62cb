//! The mechanical energy of a state: kinetic, gravitational and elastic.

use super::{ix, FlywheelModel, N, NQ};
use crate::model::contact::hertz_energy_j;

/// Mechanical energy of a state, by kind [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    pub kinetic_j: f64,
    pub gravity_j: f64,
    pub elastic_j: f64,
}

impl Energy {
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.gravity_j + self.elastic_j
    }
}

impl FlywheelModel {
    /// Mechanical energy of state `y`: kinetic (all bodies and spins), gravitational and elastic
    /// (hub symmetric stiffness, bearings, o-rings, supports, contacts, housing).
    pub fn energy(&self, y: &[f64; N]) -> Energy {
        let v = NQ;
        let p = &self.p;
        let sq = |a: f64| a * a;
        let mut ke = 0.5 * p.rotor.mass_kg * (sq(y[v]) + sq(y[v + 1]) + sq(y[v + 2]))
            + 0.5 * p.rotor.transverse_moi_kg_m2 * (sq(y[v + ix::TXR]) + sq(y[v + ix::TYR]))
            + 0.5 * p.rotor.system_polar_moi_kg_m2 * sq(y[v + ix::PHR]);
        let g = p.gravity_m_s2;
        let mut pe = -p.rotor.mass_kg * g * y[ix::ZR];
        let mut el = 0.0;
        for (base, body) in [(ix::MOTOR, &p.motor), (ix::FLYWHEEL, &p.flywheel)] {
            ke += 0.5 * body.mass_kg * (sq(y[v + base]) + sq(y[v + base + 1]) + sq(y[v + base + 2]))
                + 0.5 * body.transverse_moi_kg_m2 * (sq(y[v + base + 3]) + sq(y[v + base + 4]));
            pe -= body.mass_kg * g * y[base + 2];
            let dz = body.axial_offset_m;
            let h = &body.hub;
            let d = [y[base] - y[ix::XR] - dz * y[ix::TYR], y[base + 1] - y[ix::YR] + dz * y[ix::TXR]];
            let r = [y[base + 3] - y[ix::TXR], y[base + 4] - y[ix::TYR]];
            let kxy = 0.5 * (h.kt_xy_n_per_m + h.kt_yx_n_per_m);
            let rxy = 0.5 * (h.kr_xy_n_m_per_rad + h.kr_yx_n_m_per_rad);
            el += 0.5 * (h.kt_xx_n_per_m * sq(d[0]) + 2.0 * kxy * d[0] * d[1] + h.kt_yy_n_per_m * sq(d[1]));
            el += 0.5
                * (h.kr_xx_n_m_per_rad * sq(r[0]) + 2.0 * rxy * r[0] * r[1] + h.kr_yy_n_m_per_rad * sq(r[1]));
            el += 0.5 * h.axial_stiffness_n_per_m * sq(y[base + 2] - y[ix::ZR]);
        }
        let cb = &p.catcher;
        let ct = &p.contact;
        for j in 0..2 {
            let ii = ix::INNER[j];
            let io = ix::OUTER[j];
            ke += 0.5 * cb.inner_race_mass_kg * (sq(y[v + ii]) + sq(y[v + ii + 1]))
                + 0.5 * cb.outer_race_mass_kg * (sq(y[v + io]) + sq(y[v + io + 1]))
                + 0.5 * self.race_moi_kg_m2 * sq(y[v + ix::SPIN[j]]);
            let k = self.bearing.at(y[v + ix::SPIN[j]]);
            el += 0.5 * k.radial_n_per_m * (sq(y[ii] - y[io]) + sq(y[ii + 1] - y[io + 1]));
            el += 0.5 * p.sfd.oring_stiffness_n_per_m * (sq(y[io]) + sq(y[io + 1]));
            let e = y[io].hypot(y[io + 1]);
            if e > p.sfd.clearance_m {
                el += 0.5 * p.sfd.housing_contact_stiffness_n_per_m * sq(e - p.sfd.clearance_m);
            }
            let (pr, _) = Self::rotor_point(y, self.z_cb[j]);
            let s = (pr[0] - y[ii]).hypot(pr[1] - y[ii + 1]) - cb.radial_clearance_m;
            el += hertz_energy_j(ct.radial_stiffness_n_per_m_pow, ct.exponent, s);
        }
        ke += 0.5 * cb.inner_race_mass_kg * sq(y[v + ix::ZI2])
            + 0.5 * cb.outer_race_mass_kg * sq(y[v + ix::ZO2]);
        let k_a = self.bearing.at(y[v + ix::SPIN[1]]).axial_n_per_m;
        el += 0.5 * k_a * sq(y[ix::ZI2] - y[ix::ZO2])
            + 0.5 * cb.axial_support_stiffness_n_per_m * sq(y[ix::ZO2]);
        let s_a = y[ix::ZR] - y[ix::ZI2] - cb.axial_clearance_m;
        el += hertz_energy_j(ct.axial_stiffness_n_per_m_pow, ct.exponent, s_a);
        Energy { kinetic_j: ke, gravity_j: pe, elastic_j: el }
    }
}
