//! The virtual rig: magnetic bearings, sensors, faults, the watchdog and the fixed-rate loop,
//! around the drop physics. Library code behind ports (the [`controller::Controller`] trait, an
//! injected [`clock::Clock`]) so it runs and is tested without any network.
//!
//! One tick = one fixed period: take the controller's command (its answer to the previous tick:
//! a one-sample delay), activate due faults, drive the amplifiers and coils over the period,
//! advance the physics exactly one period (adaptive sub-steps inside, the magnetic forces from
//! the coil currents at the rotor's live position), sample the sensors. What the tick's clock is
//! (real or mock) and whether it waits for the wall (`realtime`), for the controller
//! (`lockstep`) or for nothing (`free`) belongs to the caller's loop ([`run_loop`]).
//!
//! Left to others: the network transport (`crate::transport`), detector scoring (`crate::soak`).

pub mod clock;
pub mod controller;
pub mod events;
pub mod faults;
pub mod film;
pub mod plant;
pub mod runner;
pub mod sensors;
pub mod settings;
pub mod truth;

pub use events::{EventSink, RigEvent};
pub use plant::{Rig, RigError};
pub use runner::{run_loop, InProcessRun};
pub use settings::{
    InvalidAction, LoopMode, MotorParams, OverloadPolicy, RigConfig, RigConfigError, StartState,
    WatchdogPolicy, MAX_DELAY_TICKS,
};
pub use truth::{state_digest, GroundTruth};
