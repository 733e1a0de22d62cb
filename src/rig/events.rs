//! What happens on the rig, as it happens: the events of `events.json` and of the `event` key.

use serde::Serialize;

use super::faults::Fault;
use super::settings::WatchdogPolicy;

/// Something that happened, for `events.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum RigEvent {
    FaultInjected {
        time_s: f64,
        id: u32,
        at_s: f64,
        fault: Fault,
    },
    FaultActivated {
        time_s: f64,
        id: u32,
        fault: Fault,
    },
    FaultCleared {
        time_s: f64,
        id: u32,
    },
    FirstContact {
        time_s: f64,
    },
    Watchdog {
        time_s: f64,
        silent_s: f64,
        policy: WatchdogPolicy,
    },
    CommandRejected {
        time_s: f64,
        reason: String,
    },
    MotorTripped {
        time_s: f64,
    },
    /// The controller answered sample `tick`: the run starts (or goes on after a pause).
    Armed {
        time_s: f64,
        tick: u64,
    },
    /// The overload policy judged the run invalid.
    RunInvalid {
        time_s: f64,
        reason: String,
    },
    /// The physics could not advance tick `tick` (the integrator's error): the run ends here.
    PhysicsError {
        time_s: f64,
        tick: u64,
        reason: String,
    },
}
