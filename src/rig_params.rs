//! The configuration root: the physics side of the whole config file, every table but `[rig]`,
//! and what the model and a drop read of it. Loading it is [`crate::config`]'s.

use serde::{Deserialize, Serialize};

use crate::model::params::{
    thermal_params, validate_thermal, BearingParams, BodyParams, CatcherParams, ContactParams, LossParams,
    ModelParams, RangeError, RotorParams, SfdParams,
};
use crate::sim::drop::DropParams;
use crate::sim::ode::Tolerances;
use crate::sim::scenario::{CaseParams, ScenarioParams};

/// The whole config file but its `[rig]` table: the physics, the scenario, the integrator and
/// the Table 4 cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigParams {
    pub rotor: RotorParams,
    pub motor: BodyParams,
    pub flywheel: BodyParams,
    pub catcher: CatcherParams,
    pub bearing: BearingParams,
    pub contact: ContactParams,
    pub sfd: SfdParams,
    pub losses: LossParams,
    pub scenario: ScenarioParams,
    pub integrator: Tolerances,
    /// The thermal network of each catcher bearing (the geometry it shares is filled in from
    /// `bearing.geometry` and `sfd`, see [`RigParams::thermal_params`]).
    pub thermal: crate::model::thermal::ThermalParams,
    /// Table 4, keyed by case name ("I-1" … "IV-5").
    pub cases: std::collections::BTreeMap<String, CaseParams>,
}

impl RigParams {
    /// Range checks on every value; the error names the dotted key.
    pub fn validate(&self) -> Result<(), RangeError> {
        self.rotor.validate()?;
        self.motor.validate("motor")?;
        self.flywheel.validate("flywheel")?;
        self.catcher.validate(&self.rotor)?;
        self.bearing.validate()?;
        self.contact.validate()?;
        self.sfd.validate()?;
        self.losses.validate()?;
        self.scenario.validate()?;
        validate_thermal(&self.thermal_params())?;
        self.integrator.validate()?;
        for (name, case) in &self.cases {
            case.validate(name)?;
        }
        Ok(())
    }

    /// Applies a Table 4 case's values to the rig.
    pub fn apply_case(&mut self, case: &CaseParams) {
        self.contact.mu_static = case.mu_static;
        self.contact.mu_dynamic = case.mu_dynamic;
        self.bearing.preload_n = case.preload_n;
        self.sfd.viscosity_pa_s = case.viscosity_cp_at_40c * 1e-3;
        self.scenario.side_load_n = case.side_load_n;
    }

    /// The thermal network's parameters: `[thermal]` plus the geometry it shares.
    pub fn thermal_params(&self) -> crate::model::thermal::ThermalParams {
        thermal_params(&self.thermal, &self.bearing, &self.sfd)
    }

    /// What the flywheel model reads.
    pub fn model_params(&self) -> ModelParams {
        ModelParams {
            rotor: self.rotor.clone(),
            motor: self.motor.clone(),
            flywheel: self.flywheel.clone(),
            catcher: self.catcher.clone(),
            bearing: self.bearing.clone(),
            contact: self.contact.clone(),
            sfd: self.sfd.clone(),
            losses: self.losses.clone(),
            thermal: self.thermal_params(),
            gravity_m_s2: self.scenario.gravity_m_s2,
            side_load_n: self.scenario.side_load_n,
            initial_temperature_c: self.scenario.initial_temperature_c,
            ambient_temperature_c: self.scenario.ambient_temperature_c,
        }
    }

    /// What a drop reads: the model's parameters, the scenario and the integrator's settings.
    pub fn drop_params(&self) -> DropParams {
        DropParams {
            model: self.model_params(),
            scenario: self.scenario.clone(),
            integrator: self.integrator,
        }
    }
}
