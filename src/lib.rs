//! flywheel-hil: a hardware-in-the-loop emulator of an energy-storage flywheel on active magnetic
//! bearings, with the catcher-bearing rotor-drop physics of G. Sun's drop study.
//!
//! # Layout
//! - [`model`]: the physics. Parameters of the parts ([`model::params`]), contact and friction laws
//!   ([`model::contact`]), the squeeze-film damper ([`model::damper`], [`model::sfd_fe`],
//!   [`model::sfd_table`]), bearing stiffness ([`model::bearing`], [`model::ball_bearing`]), the
//!   thermal network ([`model::thermal`]), Palmgren losses ([`model::losses`]), the magnetic
//!   bearings ([`model::amb`]) and the assembled 28-dof hybrid system with its events
//!   ([`model::flywheel`]).
//! - [`sim`]: the Runge–Kutta integrators with event location and their settings ([`sim::ode`]),
//!   the scenario and the Table 4 cases ([`sim::scenario`]), the drop ([`sim::drop`]) and the
//!   performance indices ([`sim::pis`]).
//! - [`rig_params`]: the configuration root, the whole config file but its `[rig]` table, and
//!   what the model and a drop read of it. [`config`]: loading it: the bundled default rig,
//!   config files, `--set` overrides and Table 4 cases.
//! - [`rig`]: the virtual rig, one room per concern: its settings and their checks
//!   ([`rig::settings`]), the events it says and the sink they go to ([`rig::events`]), the
//!   ground truth and state digest ([`rig::truth`]), the plant step with its actuators and fault
//!   effects ([`rig::plant`]), sensors with seeded noise ([`rig::sensors`]), faults
//!   ([`rig::faults`]), controllers ([`rig::controller`]), the clock ([`rig::clock`]), and the one
//!   loop for every mode ([`rig::runner`]: the port, the statistics, the answer ring, the overload
//!   judge, the in-process port). The rig owns what runs beside the physics: the film's preparing
//!   threads and the process's film tables ([`rig::film`]).
//! - [`transport`]: the wire contract (`proto/`), the key expressions, the codec (the one place
//!   a message is built from a rig type and back, events included), a controller's zenoh session
//!   ([`transport::node`]) and the rig's ([`transport::service`]: its loop port, the callbacks'
//!   inbox, the outbox, the link monitor, requests, what its threads share, its report).
//! - [`record`]: MCAP recording and CSV conversion. [`view`]: the Foxglove bridge and display
//!   topics. [`soak`]: fault-detector campaigns on one rig or a fleet (one worker thread per rig,
//!   handing out episodes), and scoring.
//! - [`linear`]: the levitated plant linearised about its operating point, the rig's tick map
//!   with the contract's delay, modes with their whirl, and a controller's closed loop with its
//!   sensitivity. [`commission`]: the ISO 14839-3 sensitivity sweep, fed the samples a controller
//!   sees, in-process or across the network.
//! - [`output`]: the files a run writes: JSON, CSV time series, PNG plots, Markdown tables.
//! - [`app`]: the command-line jobs.
//!
//! `model` and `sim` own no thread and keep no mutable global state (a film table is built on
//! scoped threads that end with the build). Every library module fails with
//! its own error type (`thiserror`); only [`app`], the jobs behind the command lines, collects
//! them with `anyhow`.
//!
//! The wall clock is read by the real clock of [`rig::clock`] (the loop's time comes only through
//! its `Clock`), by the network sessions and the bridge for their timeouts and latencies, and by
//! the jobs for progress and wall-time reports.

// Index loops over the fixed-size state arrays read as the equations do; NaN-aware negated
// comparisons (`!(err <= 1.0)`) are deliberate.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod app;
pub mod commission;
pub mod config;
pub mod linear;
pub mod model;
pub mod output;
pub mod record;
pub mod rig;
pub mod rig_params;
pub mod sim;
pub mod soak;
pub mod transport;
pub mod view;
