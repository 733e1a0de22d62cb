//! Catcher-bearing stiffness models: what the races see of the duplex pair between them.
//!
//! - `constant`: fixed radial and axial stiffness from the config.
//! - `quasi_static`: the preloaded DB pair's stiffness from the Hertzian ball-bearing model of
//!   [`crate::model::ball_bearing`] (Section 2.2, Eqs. 4–6), solved once per speed on a grid at
//!   start-up and interpolated (monotone cubic Hermite) at every right-hand-side evaluation —
//!   nanoseconds, no allocation.

pub use crate::model::ball_bearing::PairStiffness;
use crate::model::ball_bearing::{rpm_to_rad_s, BearingError, StiffnessTable};
use crate::model::params::{BearingModelKind, BearingParams};

/// A bearing-stiffness model, evaluated every right-hand-side call.
#[derive(Debug, Clone)]
pub enum BearingStiffness {
    Constant(PairStiffness),
    Table(StiffnessTable),
}

impl BearingStiffness {
    /// Builds the model; the `quasi_static` table solves the pair at every grid speed and fails
    /// (naming preload and speed) if a Newton–Raphson solve does not converge.
    pub fn from_params(p: &BearingParams) -> Result<Self, BearingError> {
        Ok(match p.model {
            BearingModelKind::Constant => BearingStiffness::Constant(PairStiffness {
                radial_n_per_m: p.radial_stiffness_n_per_m,
                axial_n_per_m: p.axial_stiffness_n_per_m,
                contact_angle_inner_deg: p.geometry.contact_angle_deg,
                contact_angle_outer_deg: p.geometry.contact_angle_deg,
            }),
            BearingModelKind::QuasiStatic => {
                let n = p.table_points as usize;
                let top = rpm_to_rad_s(p.table_max_speed_rev_per_min);
                let speeds: Vec<f64> = (0..n).map(|i| top * i as f64 / (n - 1) as f64).collect();
                BearingStiffness::Table(StiffnessTable::build(&p.geometry, p.preload_n, &speeds)?)
            }
        })
    }

    /// Stiffness at inner-race speed `speed_rad_s` (either sign).
    #[inline]
    pub fn at(&self, speed_rad_s: f64) -> PairStiffness {
        match self {
            BearingStiffness::Constant(k) => *k,
            BearingStiffness::Table(t) => t.lookup(speed_rad_s),
        }
    }

    /// The radial and axial stiffness [N/m] and their derivatives with respect to speed
    /// [N/m per rad/s]. A speed-dependent stiffness changes the elastic energy ½ k(ω) δ² without
    /// any force doing work on the races; the energy bookkeeping needs this rate.
    #[inline]
    pub fn at_with_speed_derivative(&self, speed_rad_s: f64) -> ([f64; 2], [f64; 2]) {
        match self {
            BearingStiffness::Constant(k) => ([k.radial_n_per_m, k.axial_n_per_m], [0.0, 0.0]),
            BearingStiffness::Table(t) => t.radial_axial_with_speed_derivative(speed_rad_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_speed_derivative_matches_finite_differences() {
        let p = crate::config::load(None, &[]).unwrap();
        let m = BearingStiffness::from_params(&p.bearing).unwrap();
        for w in [-3500.0, 150.0, 1234.5, 2500.0, 4100.0] {
            let (k, dk) = m.at_with_speed_derivative(w);
            assert_eq!(k, [m.at(w).radial_n_per_m, m.at(w).axial_n_per_m]);
            let h = 0.01;
            let fd = [
                (m.at(w + h).radial_n_per_m - m.at(w - h).radial_n_per_m) / (2.0 * h),
                (m.at(w + h).axial_n_per_m - m.at(w - h).axial_n_per_m) / (2.0 * h),
            ];
            for c in 0..2 {
                assert!(
                    (dk[c] - fd[c]).abs() <= 1e-6 * fd[c].abs().max(1.0),
                    "ω {w}: {} vs {}",
                    dk[c],
                    fd[c]
                );
            }
        }
    }
}
