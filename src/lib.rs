//! flywheel-hil: a hardware-in-the-loop emulator of an energy-storage flywheel on active magnetic
//! bearings, with the catcher-bearing rotor-drop physics of G. Sun's drop study.
//!
//! # Layout
//! - [`model`]: pure physics. Parameters ([`model::params`]), contact and friction laws
//!   ([`model::contact`]), squeeze-film damper ([`model::damper`]), bearing stiffness
//!   ([`model::bearing`]), Palmgren losses ([`model::losses`]) and the assembled 28-dof hybrid
//!   system with its events ([`model::flywheel`]).
//! - [`sim`]: the adaptive Runge–Kutta integrator with event location ([`sim::ode`]), the drop
//!   scenario ([`sim::drop`]) and the performance indices ([`sim::pis`]).
//! - [`config`]: the bundled default rig, config files, `--set` overrides and Table 4 cases.
//! - [`report`]: writing results: JSON, CSV time series, PNG plots, Markdown tables.
//! - [`rig`]: the virtual rig — magnetic bearings driven by a controller port, sensors with
//!   seeded noise, faults, the watchdog and the fixed-rate loop with an injected clock.
//! - [`transport`]: the wire contract (`proto/`), the key expressions and the codec; the zenoh
//!   session that carries them comes next.
//! - [`app`]: the command-line jobs (`drop`, `sweep`), the only place that reads the wall clock.
//!
//! Dependencies point one way: `app → transport → rig → sim → model` (and `report` beside `app`).

// Index loops over the fixed-size state arrays read as the equations do; NaN-aware negated
// comparisons (`!(err <= 1.0)`) are deliberate.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod app;
pub mod config;
pub mod model;
pub mod record;
pub mod report;
pub mod rig;
pub mod sim;
pub mod soak;
pub mod transport;
pub mod view;
