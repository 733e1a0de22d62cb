//! The contact kinematics at a state: the rotor centre at an axial plane, the rotor/inner-race
//! geometry and slip of each catcher bearing, the axial shoulder's penetration and slip, and the
//! outer race's eccentricity in the damper. The right-hand side and the state-only event values
//! both evaluate the contacts through these.

use super::{ix, FlywheelModel, N, NQ};
use crate::model::planar_norm;

/// Rotor/inner-race kinematics of one catcher bearing (see `FlywheelModel::radial_kinematics`).
pub(crate) struct RadialKinematics {
    pub(super) z: f64,
    pub(super) pr: [f64; 2],
    pub(super) pv: [f64; 2],
    pub(super) b: [f64; 2],
    pub(super) bv: [f64; 2],
    pub(super) dv: [f64; 2],
    pub(super) delta: f64,
    pub(super) n: [f64; 2],
    pub(super) t: [f64; 2],
    /// Penetration (m, > 0 in contact).
    pub(crate) s: f64,
    /// Tangential slip velocity of the journal on the bore (m/s).
    pub(crate) v_rel: f64,
}

impl FlywheelModel {
    /// Rotor-centre position and velocity at axial offset z [m, m/s].
    #[inline]
    pub fn rotor_point(y: &[f64; N], z: f64) -> ([f64; 2], [f64; 2]) {
        let v = NQ;
        (
            [y[ix::XR] + z * y[ix::TYR], y[ix::YR] - z * y[ix::TXR]],
            [y[v + ix::XR] + z * y[v + ix::TYR], y[v + ix::YR] - z * y[v + ix::TXR]],
        )
    }

    /// The rotor/inner-race geometry of catcher `j` at state `y`. [`FlywheelModel::eval`] and the
    /// state-only event values (`HybridSystem::state_event_value` in `crate::sim::system`) both use it, so an event's
    /// value is the same number whichever computed it.
    #[inline(always)]
    pub(crate) fn radial_kinematics(&self, y: &[f64; N], j: usize) -> RadialKinematics {
        let v = NQ;
        let cb = &self.p.catcher;
        let z = self.z_cb[j];
        let (pr, pv) = Self::rotor_point(y, z);
        let ii = ix::INNER[j];
        let b = [y[ii], y[ii + 1]];
        let bv = [y[v + ii], y[v + ii + 1]];
        let d = [pr[0] - b[0], pr[1] - b[1]];
        let dv = [pv[0] - bv[0], pv[1] - bv[1]];
        let delta = planar_norm(d[0], d[1]);
        let n = if delta > 0.0 {
            let inv = 1.0 / delta;
            [d[0] * inv, d[1] * inv]
        } else {
            [1.0, 0.0]
        };
        let t = [-n[1], n[0]];
        let v_rel = t[0] * dv[0] + t[1] * dv[1] + self.p.rotor.journal_radius_m * y[v + ix::PHR]
            - cb.bore_radius_m * y[v + ix::SPIN[j]];
        RadialKinematics { z, pr, pv, b, bv, dv, delta, n, t, s: delta - cb.radial_clearance_m, v_rel }
    }

    /// Penetration of the rotor shoulder into the bottom inner race's face (m, > 0 in contact).
    #[inline]
    pub(crate) fn axial_penetration_m(&self, y: &[f64; N]) -> f64 {
        y[ix::ZR] - y[ix::ZI2] - self.p.catcher.axial_clearance_m
    }

    /// Slip velocity of the axial contact at its friction radius (m/s).
    #[inline]
    pub(crate) fn axial_relative_velocity_m_s(&self, y: &[f64; N]) -> f64 {
        self.p.contact.axial_friction_radius_m * (y[NQ + ix::PHR] - y[NQ + ix::SPIN[1]])
    }

    /// Distance of catcher `j`'s outer race from the damper's centre (m).
    #[inline]
    pub(crate) fn outer_race_eccentricity_m(y: &[f64; N], j: usize) -> f64 {
        let io = ix::OUTER[j];
        planar_norm(y[io], y[io + 1])
    }
}
