//! The drop scenario and the Table 4 cases: what a drop starts from and how long it runs, and the
//! values each case of the paper's parametric study overrides.

use serde::{Deserialize, Serialize};

use crate::model::params::{Check, RangeError};

/// Drop scenario (Section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioParams {
    /// Spin speed at release [rev/min] (Table 3).
    pub initial_speed_rev_per_min: f64,
    /// Speed of the rotor assembly's radial motion at release [m/s] (unstated in the paper).
    pub initial_radial_velocity_m_s: f64,
    /// Direction of that velocity from the X axis [deg].
    pub initial_velocity_direction_deg: f64,
    /// Simulated duration [s] (Section 3: 0.5 s).
    pub duration_s: f64,
    /// Output interval [s] (Section 3: 4e-5 s).
    pub output_interval_s: f64,
    /// X-axis side load from the magnetic bearings on the rotor, F_sl [N] (Table 4).
    pub side_load_n: f64,
    /// Gravitational acceleration [m/s²] (standard gravity).
    pub gravity_m_s2: f64,
    /// Window at the end of the run over which the final whirl rate (PI 4) is averaged [s].
    pub whirl_window_s: f64,
    /// Temperature of every catcher-bearing part at release [°C] (Section 3: 27 °C).
    pub initial_temperature_c: f64,
    /// Ambient temperature [°C] (Section 3: 27 °C).
    pub ambient_temperature_c: f64,
}

impl ScenarioParams {
    /// Range checks; the error names the dotted `scenario.` key.
    pub fn validate(&self) -> Result<(), RangeError> {
        let sc = self;
        let c = Check::new("scenario");
        c.within(
            "initial_speed_rev_per_min",
            sc.initial_speed_rev_per_min,
            0.0,
            100_000.0,
            "must be in [0, 100000] rev/min",
        )?;
        c.within(
            "initial_radial_velocity_m_s",
            sc.initial_radial_velocity_m_s,
            0.0,
            10.0,
            "must be in [0, 10] m/s",
        )?;
        c.finite("initial_velocity_direction_deg", sc.initial_velocity_direction_deg)?;
        c.within("duration_s", sc.duration_s, 0.0, 3600.0, "must be in (0, 3600] s")?;
        c.positive("duration_s", sc.duration_s)?;
        c.within("output_interval_s", sc.output_interval_s, 1e-7, 1.0, "must be in [1e-7, 1] s")?;
        c.finite("side_load_n", sc.side_load_n)?;
        c.within("gravity_m_s2", sc.gravity_m_s2, 0.0, 100.0, "must be in [0, 100]")?;
        c.positive("whirl_window_s", sc.whirl_window_s)?;
        c.within(
            "initial_temperature_c",
            sc.initial_temperature_c,
            -60.0,
            200.0,
            "must be in [-60, 200] °C",
        )?;
        c.within(
            "ambient_temperature_c",
            sc.ambient_temperature_c,
            -60.0,
            200.0,
            "must be in [-60, 200] °C",
        )?;
        Ok(())
    }
}
/// One Table 4 case: the values it overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseParams {
    pub mu_static: f64,
    pub mu_dynamic: f64,
    pub preload_n: f64,
    pub viscosity_cp_at_40c: f64,
    pub side_load_n: f64,
    /// Whether `sweep --cases all` (and the case's group) runs it; a variant that is not (a
    /// reading of Table 4 kept beside the one the sweep runs) runs only when named.
    #[serde(default = "in_sweep_default")]
    pub in_sweep: bool,
}

fn in_sweep_default() -> bool {
    true
}

impl CaseParams {
    /// Range checks; the error names the dotted `cases.{name}.` key.
    pub fn validate(&self, name: &str) -> Result<(), RangeError> {
        let case = self;
        let prefix = format!("cases.{name}");
        let c = Check::new(&prefix);
        c.within("mu_static", case.mu_static, 0.0, 2.0, "must be in [0, 2]")?;
        c.within("mu_dynamic", case.mu_dynamic, 0.0, case.mu_static, "must be in [0, mu_static]")?;
        c.non_negative("preload_n", case.preload_n)?;
        c.within("viscosity_cp_at_40c", case.viscosity_cp_at_40c, 0.0, 10_000.0, "must be in [0, 10000] cP")?;
        Ok(())
    }
}
