//! What a service saw over its whole run: its final report.

use serde::Serialize;

use crate::rig::runner::Percentiles;

/// An orbit radius at each catcher plane [µm].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Orbit {
    pub top: f64,
    pub bottom: f64,
}

/// What the service saw over the whole run (the `rig.json` of the demo).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServiceReport {
    pub mode: String,
    pub tick_rate_hz: f64,
    /// The timing contract's delay d (`rig.command_delay_ticks`).
    pub command_delay_ticks: u32,
    /// False when the overload policy judged the run invalid; `invalid_reason` says why.
    pub valid: bool,
    pub invalid_reason: Option<String>,
    pub ticks: u64,
    /// Wall time of the run (armed, not paused) [s].
    pub wall_time_s: f64,
    pub achieved_rate_hz: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    pub overruns: u64,
    pub overruns_rig: u64,
    pub overruns_machine: u64,
    pub max_overrun_streak: u64,
    pub max_lag_us: f64,
    /// Task execution time per tick: wall time and the loop thread's CPU time.
    pub tet_wall: Percentiles,
    pub tet_cpu: Percentiles,
    /// The loop thread's CPU time per tick split in two: the rig's tick (physics, sensors,
    /// faults) and the rest (encoding and publishing the sample, the slow outputs, statistics).
    pub tet_cpu_physics: Percentiles,
    pub tet_cpu_io: Percentiles,
    /// Sample published → its answer received.
    pub round_trip: Percentiles,
    /// Per tick, the wall time spent waiting for the due answer, and that wait's share of the
    /// tick [%].
    pub controller_wait: Percentiles,
    pub controller_wait_s: f64,
    pub controller_share_p50_pct: f64,
    pub controller_share_p99_pct: f64,
    /// Ticks that had an answer due; of them, on time (there at the tick's start), waited for
    /// (came within the wait), late (held the last one).
    pub commands_due: u64,
    pub commands_on_time: u64,
    pub commands_waited: u64,
    pub late_commands: u64,
    pub max_late_streak: u64,
    /// Streak length → how many late streaks of that length.
    pub late_streaks: std::collections::BTreeMap<u64, u64>,
    /// Answers that came after their tick (never applied).
    pub late_arrivals: u64,
    /// Ticks run without their due answer (= `late_commands`).
    pub missed_commands: u64,
    pub last_answered_tick: u64,
    /// Times the loop armed (once per epoch).
    pub armings: u64,
    /// Messages that did not decode or failed the checks (commands, fault and control requests).
    pub rejected_messages: u64,
    /// Commands refused by the rig itself (see the rig's checks).
    pub rejected_commands: u64,
    /// Commands from a controller id other than the armed one.
    pub foreign_commands: u64,
    /// The foreign commands by sender id (the first [`super::MAX_FOREIGN_IDS`] ids; the rest
    /// under [`super::OTHER_IDS`]).
    pub foreign_commands_by_id: std::collections::BTreeMap<String, u64>,
    pub duplicate_commands: u64,
    /// Answers from another epoch.
    pub stale_commands: u64,
    /// Answers to samples not yet published.
    pub unpublished_commands: u64,
    pub dropped_outputs: u64,
    pub fault_requests: u64,
    pub control_requests: u64,
    pub watchdog_events: u64,
    /// Times the driving controller's liveliness token went (it crashed, or the network between
    /// lost it), and how long it stayed away in all [s of wall time]. In lockstep and paced the
    /// loop waits for it and arms again when it answers.
    pub controller_absences: u64,
    pub controller_absent_s: f64,
    /// Times this rig's session lost every router and peer, and for how long in all [s of wall
    /// time]; zenoh reconnects to the configured endpoints.
    pub link_outages: u64,
    pub link_outage_s: f64,
    pub first_contact_s: Option<f64>,
    pub bearing_failed_at_s: Option<f64>,
    /// Largest healthy orbit at the top and bottom catcher planes [µm].
    pub levitated_max_orbit_um: Orbit,
    /// Wall-clock task execution time per tick [µs] (the full percentiles are in `tet_wall`).
    pub tet_p50_us: f64,
    pub tet_p99_us: f64,
    pub tet_max_us: f64,
    /// Real-time settings that could not be applied.
    pub warnings: Vec<String>,
}
