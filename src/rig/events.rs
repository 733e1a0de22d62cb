//! What happens on the rig, as it happens: one enum for every event the rig, its loop and its
//! service say (the records of `events.json`, the `event` key's messages), and the sink they are
//! said into.

use serde::{Deserialize, Serialize};

use super::faults::Fault;
use super::settings::WatchdogPolicy;

/// Where events are said: the loop's port (which publishes them), a run's record, a test's list.
pub trait EventSink {
    fn emit(&mut self, event: RigEvent);
}

impl EventSink for Vec<RigEvent> {
    fn emit(&mut self, event: RigEvent) {
        self.push(event);
    }
}

/// Something that happened. Serialised with its kind under `event` and its fields beside it: a
/// record of `events.json` and the detail of an `event` message alike.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// The driving controller's liveliness token was withdrawn (it crashed, or the network
    /// between lost it); `policy` says what the rig does: `wait` for it or leave it to the
    /// `watchdog`.
    ControllerLost {
        controller_id: String,
        tick: u64,
        epoch: u64,
        policy: String,
    },
    /// It came back after `absent_s` of wall time.
    ControllerBack {
        controller_id: String,
        tick: u64,
        epoch: u64,
        lost_at_tick: u64,
        absent_s: f64,
    },
    /// The rig drives from controller `to` from now on.
    ControllerTakeover {
        from: String,
        to: String,
        tick: u64,
        epoch: u64,
    },
    /// Commands from `controller_id` were refused: the rig drives from another.
    ForeignController {
        controller_id: String,
        driving_controller_id: String,
        tick: u64,
        epoch: u64,
    },
    /// The rig paused itself at the tick it was asked to (a soak episode's end).
    Paused {
        tick: u64,
        epoch: u64,
    },
    /// The rig's session lost every router and peer; zenoh reconnects.
    LinkLost {
        tick: u64,
    },
    /// It is connected again after `outage_s` of wall time.
    LinkRestored {
        tick: u64,
        lost_at_tick: u64,
        outage_s: f64,
        neighbours: usize,
    },
}

impl RigEvent {
    /// The event's kind: its tag under `event` (the `kind` of its message).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::FaultInjected { .. } => "fault_injected",
            Self::FaultActivated { .. } => "fault_activated",
            Self::FaultCleared { .. } => "fault_cleared",
            Self::FirstContact { .. } => "first_contact",
            Self::Watchdog { .. } => "watchdog",
            Self::CommandRejected { .. } => "command_rejected",
            Self::MotorTripped { .. } => "motor_tripped",
            Self::Armed { .. } => "armed",
            Self::RunInvalid { .. } => "run_invalid",
            Self::PhysicsError { .. } => "physics_error",
            Self::ControllerLost { .. } => "controller_lost",
            Self::ControllerBack { .. } => "controller_back",
            Self::ControllerTakeover { .. } => "controller_takeover",
            Self::ForeignController { .. } => "foreign_controller",
            Self::Paused { .. } => "paused",
            Self::LinkLost { .. } => "link_lost",
            Self::LinkRestored { .. } => "link_restored",
        }
    }
}
