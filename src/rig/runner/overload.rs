//! The overload judge: late answers and overruns, in a row and within one second, against the
//! policy of a real-time run.

use super::super::events::{EventSink, RigEvent};
use super::Runner;

/// Events within the last second, for a per-second limit, in a fixed ring (no allocation once
/// built).
pub(super) struct PerSecond {
    times_ns: Vec<u64>,
    head: usize,
    len: usize,
}

impl PerSecond {
    pub(super) fn new(limit: u32) -> Self {
        Self { times_ns: vec![0; limit as usize + 1], head: 0, len: 0 }
    }
    /// Records an event at `t_ns`; true when more than the limit fell within the last second.
    pub(super) fn record(&mut self, t_ns: u64) -> bool {
        let cap = self.times_ns.len();
        self.times_ns[self.head] = t_ns;
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
        // The oldest of limit + 1 events.
        self.len == cap && t_ns.saturating_sub(self.times_ns[self.head % cap]) < 1_000_000_000
    }
}

/// One of the policy's two limits on late answers or overruns: how many in a row, how many
/// within one second; `held_s`, the tick period when a streak holds a command (late answers),
/// so that the reason says for how long.
#[derive(Debug, Clone, Copy)]
pub(super) struct Limit {
    pub(super) in_a_row: u32,
    pub(super) per_s: u32,
    pub(super) held_s: Option<f64>,
}

impl Runner {
    /// Judges one more late answer or overrun (`what`) against its `limit`: `streak` of them in a
    /// row, and whether more than the limit fell within the last second (`over_per_s`).
    pub(super) fn judge(
        &mut self,
        time_s: f64,
        events: &mut dyn EventSink,
        what: &str,
        streak: u64,
        over_per_s: bool,
        limit: Limit,
    ) {
        let Limit { in_a_row: max_streak, per_s: max_per_s, held_s } = limit;
        if !self.status.valid {
            return;
        }
        if streak >= u64::from(max_streak) {
            let reason = match held_s {
                Some(t) => format!(
                    "{streak} {what} in a row: the command held {:.1} ms (limit {:.1} ms)",
                    streak as f64 * t * 1e3,
                    f64::from(max_streak - 1) * t * 1e3
                ),
                None => format!("{streak} {what} in a row (limit {max_streak})"),
            };
            self.invalidate(time_s, events, reason);
        } else if over_per_s {
            self.invalidate(time_s, events, format!("more than {max_per_s} {what} within one second"));
        }
    }

    pub(super) fn invalidate(&mut self, time_s: f64, events: &mut dyn EventSink, reason: String) {
        if self.status.valid {
            events.emit(RigEvent::RunInvalid { time_s, reason: reason.clone() });
            tracing::warn!("run invalid: {reason}");
            self.status.valid = false;
            self.status.invalid_reason = Some(reason);
        }
    }
}
