//! The loop's statistics: live counts ([`LoopStatus`]), the window between status messages, the
//! percentiles of its timings and a finished run's [`RunReport`].

use hdrhistogram::Histogram;
use serde::Serialize;

/// Late streaks at least this long are counted together (the loop counts them in a fixed array).
pub const LONG_STREAK: u64 = 128;

/// Percentiles of one timing [µs].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl Percentiles {
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            count: h.len(),
        }
    }
}

pub(super) fn histogram() -> Histogram<u64> {
    // 1 ns to 100 s at 3 significant digits; fixed bounds, so recording never allocates.
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid histogram bounds")
}

/// Timings since the last [`Port::status`] [ns].
pub struct Window {
    pub tet_wall: Histogram<u64>,
    pub tet_cpu: Histogram<u64>,
    pub round_trip: Histogram<u64>,
    /// Ticks run, and the wall time since the window opened.
    pub ticks: u64,
    pub wall_ns: u64,
    pub(super) started_ns: u64,
}

impl Window {
    pub(super) fn new() -> Self {
        Self {
            tet_wall: histogram(),
            tet_cpu: histogram(),
            round_trip: histogram(),
            ticks: 0,
            wall_ns: 0,
            started_ns: 0,
        }
    }
    pub(super) fn reset(&mut self, now_ns: u64) {
        for h in [&mut self.tet_wall, &mut self.tet_cpu, &mut self.round_trip] {
            h.reset();
        }
        (self.ticks, self.wall_ns, self.started_ns) = (0, 0, now_ns);
    }
    /// Ticks per wall second over the window.
    pub fn rate_hz(&self) -> f64 {
        if self.wall_ns == 0 {
            0.0
        } else {
            self.ticks as f64 * 1e9 / self.wall_ns as f64
        }
    }
}

/// The loop's live counts (what a status message carries).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopStatus {
    pub mode: String,
    pub command_delay_ticks: u32,
    pub armed: bool,
    pub paused: bool,
    /// False once the overload policy judged the run invalid (see `invalid_reason`).
    pub valid: bool,
    pub invalid_reason: Option<String>,
    pub ticks: u64,
    /// Ticks that had an answer due (from tick d of each epoch on).
    pub commands_due: u64,
    /// Due answers that were there when their tick started.
    pub commands_on_time: u64,
    /// Due answers that came while their tick waited for them (realtime: within
    /// `command_wait_s`; lockstep and paced: within the timeout).
    pub commands_waited: u64,
    /// Due answers that had not come by the end of the wait: the last answer was held.
    pub late_commands: u64,
    pub max_late_streak: u64,
    /// Answers that came after their tick had run without them (never applied).
    pub late_arrivals: u64,
    pub duplicate_commands: u64,
    /// Answers from another epoch.
    pub stale_commands: u64,
    /// Answers to samples not published yet: forged or confused.
    pub unpublished_commands: u64,
    pub overruns: u64,
    /// Overruns whose tick's thread CPU time alone exceeded the period.
    pub overruns_rig: u64,
    pub overruns_machine: u64,
    pub max_overrun_streak: u64,
    /// How far the loop fell behind its schedule at worst [µs] (realtime).
    pub max_lag_us: f64,
    /// Simulated time run and the wall time it took (armed, not paused) [s].
    pub simulated_s: f64,
    pub wall_s: f64,
    /// Wall time the ticks spent waiting for their due answers [s].
    pub controller_wait_s: f64,
    /// The newest sample whose answer drove a tick.
    pub last_answered_tick: u64,
    /// Times the loop armed (once per epoch).
    pub armings: u64,
}

impl LoopStatus {
    /// Simulated seconds per wall second.
    pub fn realtime_factor(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.simulated_s / self.wall_s
        } else {
            0.0
        }
    }
    /// Share of the due answers that were on time (there at the tick's start or within the wait).
    pub fn on_time_share(&self) -> f64 {
        if self.commands_due == 0 {
            1.0
        } else {
            (self.commands_on_time + self.commands_waited) as f64 / self.commands_due as f64
        }
    }
}

/// What a finished run hands back.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunReport {
    #[serde(flatten)]
    pub status: LoopStatus,
    pub realtime_factor: f64,
    pub achieved_rate_hz: f64,
    /// Task execution time per tick (from the due answer in hand to the sample and the slow
    /// outputs out): wall time, the loop thread's CPU time, and its CPU time split into the
    /// rig's tick and the rest.
    pub tet_wall: Percentiles,
    pub tet_cpu: Percentiles,
    pub tet_cpu_physics: Percentiles,
    pub tet_cpu_io: Percentiles,
    /// Sample published → its answer arrived.
    pub round_trip: Percentiles,
    /// Per tick, the wall time waited for the due answer.
    pub controller_wait: Percentiles,
    /// Per tick, the share of the tick's wall time spent waiting for the controller (paced),
    /// in percent.
    pub controller_share_p50_pct: f64,
    pub controller_share_p99_pct: f64,
    /// Lengths of the late-answer streaks: streak length → how many (the key
    /// [`LONG_STREAK`] counts that length and every longer one).
    pub late_streaks: std::collections::BTreeMap<u64, u64>,
    /// Every tick's wall execution time [ns], when asked for.
    #[serde(skip)]
    pub tet_ns: Vec<u64>,
}

impl RunReport {
    /// Percentile of the kept per-tick execution times [µs] (needs `keep_tet`).
    pub fn tet_percentile_us(&self, q: f64) -> f64 {
        percentile_us(&self.tet_ns, q)
    }
}

/// The `q` quantile of durations in ns, in µs (0 for none).
pub fn percentile_us(ns: &[u64], q: f64) -> f64 {
    if ns.is_empty() {
        return 0.0;
    }
    let mut v = ns.to_vec();
    v.sort_unstable();
    let i = ((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
    v[i] as f64 / 1e3
}
