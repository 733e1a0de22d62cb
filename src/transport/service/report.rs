//! What a service saw over its whole run: its final report.

use serde::Serialize;

use crate::rig::runner::RunReport;

/// An orbit radius at each catcher plane [µm].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Orbit {
    pub top: f64,
    pub bottom: f64,
}

/// What the service saw over the whole run (the `rig.json` of the demo): the loop's report, its
/// keys flattened beside the service's own.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServiceReport {
    /// The loop's counts and timings. Its `stale_commands` and `unpublished_commands` include
    /// those the command callback refused before they reached the loop.
    #[serde(flatten)]
    pub run: RunReport,
    pub tick_rate_hz: f64,
    /// Wall time of the run (armed, not paused) [s] (= `wall_s`).
    pub wall_time_s: f64,
    /// Ticks run without their due answer (= `late_commands`).
    pub missed_commands: u64,
    /// Messages that did not decode or failed the checks (commands, fault and control requests).
    pub rejected_messages: u64,
    /// Commands refused by the rig itself (see the rig's checks).
    pub rejected_commands: u64,
    /// Commands from a controller id other than the armed one.
    pub foreign_commands: u64,
    /// The foreign commands by sender id (the first [`super::MAX_FOREIGN_IDS`] ids; the rest under
    /// [`super::OTHER_IDS`]).
    pub foreign_commands_by_id: std::collections::BTreeMap<String, u64>,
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
