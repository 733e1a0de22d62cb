//! The integrator's settings: the one-step method and the error control, as the `[integrator]`
//! table of the config gives them.

use serde::{Deserialize, Serialize};

use crate::model::params::{Check, RangeError};

/// The one-step method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Explicit Dormand–Prince 5(4) with Hairer's 4th-order dense output.
    DormandPrince5,
    /// Linearly implicit ROS34PW2 on the system's stiff block ([`HybridSystem::stiff_block`](super::HybridSystem::stiff_block)),
    /// explicit elsewhere; cubic Hermite dense output.
    RosenbrockW,
    /// Kennedy & Carpenter's additive ARK4(3)6L[2]SA: the system's linear blocks
    /// ([`HybridSystem::linear_blocks`](super::HybridSystem::linear_blocks), a held film damping) by its L-stable ESDIRK, the rest
    /// by its explicit table (stable along the imaginary axis to ±4.0); six evaluations a step,
    /// cubic Hermite dense output.
    ImexArk4,
    /// Explicit Kutta–Merson 4(3): five stages, order 4, with Merson's error estimate; cubic
    /// Hermite dense output. Its stability region reaches ±3.46i on the imaginary axis, where
    /// Dormand–Prince's reaches only ≈ ±1 (±1.95 at 1.3% damping): for lightly damped fast
    /// modes it allows 1.8× the step for 5/6 of the evaluations per step. The default, as in the
    /// bundled config.
    #[default]
    KuttaMerson4,
}

/// Settings of the error control and the method: the config's `[integrator]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    pub rtol: f64,
    /// Absolute tolerances by kind of state component: a system assigns them to its components
    /// in [`HybridSystem::absolute_tolerance`](super::HybridSystem::absolute_tolerance).
    /// Positions [m].
    pub atol_position_m: f64,
    /// Angles [rad].
    pub atol_angle_rad: f64,
    /// Velocities [m/s].
    pub atol_velocity_m_s: f64,
    /// Angular rates [rad/s].
    pub atol_rate_rad_s: f64,
    /// Energies (and impulses, which share it) [J].
    pub atol_energy_j: f64,
    /// Temperatures [°C].
    pub atol_temperature_c: f64,
    /// Smallest step before the integrator gives up [s].
    pub min_step_s: f64,
    /// Largest step [s].
    pub max_step_s: f64,
    /// Most events allowed at one instant before the run is declared Zeno.
    pub max_events_per_instant: u32,
    /// `kutta_merson4` (the offline default) or `dormand_prince5` (explicit), `rosenbrock_w` (the
    /// catcher bearings' races and the rotor linearly implicit), or `imex_ark4` (the held film's
    /// damping implicit, the rest explicit: the rig's method).
    pub method: Method,
    /// Rosenbrock-W only: accepted steps a block Jacobian is reused for before it is
    /// re-evaluated (it is also re-evaluated after every event and after a rejected step).
    pub jacobian_max_age: u32,
    /// > 0: fixed steps of this size [s] (cut at events and at the target; `max_step_s` does
    /// > not apply), every step accepted whatever its error estimate; only a non-finite trial
    /// > step is retried smaller. 0: adaptive.
    /// > The real-time rig's option: a tick then costs the same number of evaluations whatever
    /// > the motion, and the method must be stable at this step for the system's fastest modes.
    pub fixed_step_s: f64,
}

impl Tolerances {
    /// Range checks; the error names the dotted `integrator.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let i = self;
        let c = Check::new("integrator");
        c.within("rtol", i.rtol, 1e-13, 1e-2, "must be in [1e-13, 1e-2]")?;
        c.positive("atol_position_m", i.atol_position_m)?;
        c.positive("atol_angle_rad", i.atol_angle_rad)?;
        c.positive("atol_velocity_m_s", i.atol_velocity_m_s)?;
        c.positive("atol_rate_rad_s", i.atol_rate_rad_s)?;
        c.positive("atol_energy_j", i.atol_energy_j)?;
        c.positive("atol_temperature_c", i.atol_temperature_c)?;
        c.positive("min_step_s", i.min_step_s)?;
        c.positive("max_step_s", i.max_step_s)?;
        if i.min_step_s >= i.max_step_s {
            return Err(RangeError {
                key: "integrator.min_step_s".into(),
                value: i.min_step_s,
                reason: "must be smaller than integrator.max_step_s",
            });
        }
        c.within("max_events_per_instant", i.max_events_per_instant as f64, 1.0, 1e6, "must be >= 1")?;
        c.within("jacobian_max_age", i.jacobian_max_age as f64, 1.0, 1e6, "must be >= 1")?;
        c.within("fixed_step_s", i.fixed_step_s, 0.0, 1e-3, "must be 0 (adaptive) or a step in (0, 1e-3] s")?;
        if i.fixed_step_s > 0.0 && i.fixed_step_s < i.min_step_s {
            return Err(RangeError {
                key: "integrator.fixed_step_s".into(),
                value: i.fixed_step_s,
                reason: "must not be below integrator.min_step_s",
            });
        }
        Ok(())
    }
}
