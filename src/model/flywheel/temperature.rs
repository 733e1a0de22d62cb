//! What the catcher bearings' temperatures do to the mechanics: the node temperatures in the
//! state, the damper oil's viscosity at its film temperature, and the thermally induced ball load
//! of Eqs. 18–21.

use super::{FlywheelModel, N, NT, TEMP};
use crate::model::thermal::{self, ThermalParams};

/// The ball/raceway relative expansion (m) of Eqs. 18–21 for node temperature rises `rise_k` over
/// the initial temperature: outer raceway growth (journal and outer race as one ring), inner
/// raceway growth, ball growth, combined along the contact line of cosine `cos_contact_angle`.
pub fn relative_expansion_of_rises_m(tp: &ThermalParams, rise_k: &[f64; NT], cos_contact_angle: f64) -> f64 {
    let eps_i =
        thermal::inner_race_expansion_m(tp, rise_k[thermal::INNER_RACE], rise_k[thermal::INNER_LUBRICANT]);
    let eps_e =
        thermal::outer_race_expansion_m(tp, rise_k[thermal::OUTER_LUBRICANT], rise_k[thermal::JOURNAL]);
    let eps_b = thermal::ball_expansion_m(tp, rise_k[thermal::BALL]);
    thermal::relative_expansion_m(eps_b, eps_i, eps_e, cos_contact_angle)
}

impl FlywheelModel {
    /// Node temperatures of catcher j's thermal network [°C], in [`thermal::NODE_NAMES`] order.
    #[inline]
    pub fn temperatures(y: &[f64; N], j: usize) -> [f64; NT] {
        let mut t = [0.0; NT];
        t.copy_from_slice(&y[TEMP[j]..TEMP[j] + NT]);
        t
    }

    /// Damper-oil viscosity of catcher j at its film temperature, μ exp(−β (T_film − T_μ)) with
    /// μ the film's viscosity at T_μ (`sfd.viscosity_temperature_c`) [Pa s].
    #[inline]
    pub fn film_viscosity_pa_s(&self, y: &[f64; N], j: usize) -> f64 {
        let dt = y[TEMP[j] + thermal::FILM] - self.p.sfd.viscosity_temperature_c;
        thermal::oil_viscosity_pa_s(
            self.p.sfd.viscosity_pa_s,
            self.p.thermal.damper_oil_viscosity_beta_per_c,
            dt,
        )
    }

    /// Thermally induced ball load (Eqs. 18–21) from node temperatures [N]. The relative
    /// expansion is linear in the node rises (Eqs. 18–20 and the text after Eq. 21), so it is the
    /// dot product of the rises with `induced_expansion_per_k`, the expansion each node's unit
    /// rise gives (from [`relative_expansion_of_rises_m`], at construction).
    pub(super) fn induced_load_n(&self, temps: &[f64; NT]) -> f64 {
        let t0 = self.p.initial_temperature_c;
        let mut eps = 0.0;
        for k in 0..NT {
            eps += self.induced_expansion_per_k[k] * (temps[k] - t0);
        }
        thermal::thermally_induced_load_n(self.induced_load_stiffness, eps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-kelvin coefficients reproduce Eqs. 18–21 evaluated on the rises themselves, for
    /// rises of either sign and very different sizes per node (the load's 1.5 power included).
    #[test]
    fn induced_load_from_coefficients_matches_the_expansion_formulas() {
        let p = crate::config::load(None, &[]).unwrap();
        let t0 = p.scenario.initial_temperature_c;
        let m = FlywheelModel::new(p.model_params()).unwrap();
        let cos = m.p.bearing.geometry.contact_angle_deg.to_radians().cos();
        let mut loaded = 0;
        for case in 0..40u32 {
            let rise: [f64; NT] = std::array::from_fn(|k| {
                let x = ((case * 7 + k as u32 * 13) % 23) as f64 - 6.0;
                x * (1.0 + k as f64) * 0.7
            });
            let temps: [f64; NT] = std::array::from_fn(|k| t0 + rise[k]);
            let eps = relative_expansion_of_rises_m(&m.p.thermal, &rise, cos);
            let want = thermal::thermally_induced_load_n(m.induced_load_stiffness, eps);
            let got = m.induced_load_n(&temps);
            assert!((got - want).abs() <= 1e-12 * want.abs() + 1e-9, "case {case}: {got} vs {want}");
            loaded += (want > 1.0) as u32;
        }
        assert!(loaded > 5, "the cases must include loaded bearings: {loaded}");
    }
}
