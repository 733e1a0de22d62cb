//! Simulation: the integrator, the drop scenario, performance indices and case sweeps.
//! Reads no wall clock and does no network I/O.

pub mod drop;
pub mod ode;
pub mod pis;
pub mod system;
