//! Simulation: the integrator, the drop scenario and the Table 4 cases, performance indices.
//! Reads no wall clock and does no network I/O.

pub mod drop;
pub mod ode;
pub mod pis;
pub mod scenario;
pub mod system;
