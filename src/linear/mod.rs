//! The levitated plant as a linear model to design a controller against, and the loop a
//! controller closes on it: the continuous plant about its operating point ([`plant`]), the rig's
//! exact tick map with the timing contract's delay ([`discrete`]), eigenvalues with their whirl
//! ([`modes`]), and the closed loop with its ISO 14839-3 sensitivity ([`feedback`]).

pub mod discrete;
pub mod feedback;
pub mod modes;
pub mod plant;

pub use discrete::DiscretePlant;
pub use feedback::ClosedLoop;
pub use modes::{Mode, Whirl};
pub use plant::{LinearError, LinearPlant};

use crate::rig::RigConfig;
use crate::rig_params::RigParams;

/// The rig's reference controller closed on its plant at `speed_rev_per_min`, with the
/// contract's delay `delay_ticks`.
pub fn reference_loop(
    params: &RigParams,
    cfg: &RigConfig,
    speed_rev_per_min: f64,
    delay_ticks: u32,
) -> Result<(LinearPlant, DiscretePlant, ClosedLoop), LinearError> {
    let plant = LinearPlant::new(params, cfg, speed_rev_per_min)?;
    let discrete = DiscretePlant::new(&plant, cfg.tick_rate_hz, delay_ticks);
    let laws = std::array::from_fn(|k| cfg.controller.axis_law(k, cfg.tick_rate_hz));
    let closed = ClosedLoop::new(&discrete, &laws);
    Ok((plant, discrete, closed))
}

/// The plant's modes, open loop and closed by the reference controller, at one speed: a column
/// of the Campbell diagram.
#[derive(Debug, Clone)]
pub struct CampbellColumn {
    pub speed_rev_per_min: f64,
    pub open_loop: Vec<Mode>,
    pub closed_loop: Vec<Mode>,
}

/// The Campbell diagram's columns at `speeds`.
pub fn campbell(
    params: &RigParams,
    cfg: &RigConfig,
    speeds_rev_per_min: &[f64],
    delay_ticks: u32,
) -> Result<Vec<CampbellColumn>, LinearError> {
    speeds_rev_per_min
        .iter()
        .map(|&speed| {
            let (plant, _, closed) = reference_loop(params, cfg, speed, delay_ticks)?;
            Ok(CampbellColumn {
                speed_rev_per_min: speed,
                open_loop: modes::continuous_modes(&plant.a, &plant.mech),
                closed_loop: modes::discrete_modes(&closed.a, closed.dt_s, &plant.mech),
            })
        })
        .collect()
}
