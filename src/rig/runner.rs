//! The rig's one loop: arming, the timing contract, pacing and the overload policy, for every
//! mode, on an injected [`Clock`] and behind a [`Port`] that only moves samples and answers.
//!
//! # The timing contract
//! - **Samples.** Sample k is the rig's sensor reading at t = k·T (T the tick period). Tick k
//!   integrates the plant from (k−1)·T to k·T and ends by publishing sample k. Sample 0 is the
//!   start state.
//! - **Arming.** No tick runs until the controller has answered the current sample (sample 0 of a
//!   fresh rig or of a new epoch). The sample is sent again every `resend` until it is answered;
//!   past `arm_timeout` the run ends with [`LoopError::NotArmed`], naming who was waited for and
//!   on which key. The run's clock starts (t = 0 of the wall) when the loop is armed.
//! - **Delay d** (`rig.command_delay_ticks`, d ≥ 1). The answer to sample k drives the coils from
//!   tick k + d on, whatever tick it arrived in: an early answer waits in a buffer of
//!   [`MAX_DELAY_TICKS`] slots. Ticks 1 … d−1 of an epoch run on the rig's start command (the
//!   weight's feedforward, nothing radial).
//! - **Late.** At the start of tick k + d an answer to sample k that is not there yet is waited
//!   for: in `realtime` up to `rig.command_wait_s` (a bounded part of the period), in `lockstep`
//!   and `paced` up to `lockstep_timeout` (re-sending the sample), in `free` not at all. One that
//!   has not come by then is counted late; the last answer stays in force and the watchdog
//!   judges the silence — in wall time in `realtime`, in ticks (× T) otherwise. An answer that
//!   comes after its tick is counted as a late arrival and never applied.
//! - **Duplicates and strangers.** A second answer to the same sample is counted and ignored (the
//!   first one counts); so is one from another epoch (stale) or to a sample not yet published.
//!
//! Lockstep at delay d and a realtime run at the same d in which no answer was late drive the
//! plant with the same commands at the same ticks, so their trajectories are the same bits.
//!
//! # Modes
//! `realtime` starts tick k at the wall time (k−1)·T after arming; a tick that ends after its
//! period is an overrun, and the next tick starts at once (the schedule realigns: the lost time
//! is not made up in a burst). `paced` is lockstep that never starts tick k before
//! (k−1)·T / speed of wall time: nothing is ever late, and the achieved real-time factor is what
//! the machine gives. `lockstep` and `free` do not look at the wall.
//!
//! # Overload policy (realtime)
//! Past the startup window, too many overruns or late answers in a row or within one second make
//! the run **invalid**: a [`RigEvent::RunInvalid`], `valid = false` with the reason, and the run
//! stops or continues as configured. In the other modes nothing can be late on the wall.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use super::clock::Clock;
use super::controller::{Command, Controller, Observation};
use super::{LoopMode, Rig, RigEvent};
use crate::sim::ode::IntegrationError;

/// Late streaks at least this long are counted together (the loop counts them in a fixed array).
pub const LONG_STREAK: u64 = 128;

/// The largest `rig.command_delay_ticks`.
pub const MAX_DELAY_TICKS: u32 = 32;
/// Answer slots: more than the largest delay, so a slot is never reused while it may be due.
const RING: usize = 64;

/// What the loop does once its run is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InvalidAction {
    /// End the run after the tick that made it invalid.
    Stop,
    /// Keep running, flagged invalid.
    Continue,
}

/// When a realtime run stops being a valid real-time run (`[rig.overload]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverloadPolicy {
    /// Wall time after arming in which overruns and late answers are counted but tolerated [s].
    pub startup_window_s: f64,
    /// Overruns in a row that make the run invalid.
    pub max_consecutive_overruns: u32,
    /// Overruns within any one second of wall time that make the run invalid.
    pub max_overruns_per_s: u32,
    /// Late answers in a row that make the run invalid.
    pub max_consecutive_late: u32,
    /// Late answers within any one second of wall time that make the run invalid.
    pub max_late_per_s: u32,
    pub on_invalid: InvalidAction,
}

impl Default for OverloadPolicy {
    fn default() -> Self {
        Self {
            startup_window_s: 0.2,
            max_consecutive_overruns: 20,
            max_overruns_per_s: 2000,
            max_consecutive_late: 5,
            max_late_per_s: 10,
            on_invalid: InvalidAction::Stop,
        }
    }
}

impl OverloadPolicy {
    pub fn validate(&self) -> Result<(), super::RigConfigError> {
        if !(self.startup_window_s.is_finite() && self.startup_window_s >= 0.0) {
            return Err(super::RigConfigError::range(
                "overload.startup_window_s",
                self.startup_window_s,
                "≥ 0",
            ));
        }
        for (k, v) in [
            ("max_consecutive_overruns", self.max_consecutive_overruns),
            ("max_overruns_per_s", self.max_overruns_per_s),
            ("max_consecutive_late", self.max_consecutive_late),
            ("max_late_per_s", self.max_late_per_s),
        ] {
            if !(1..=1_000_000).contains(&v) {
                return Err(super::RigConfigError::range(
                    format!("overload.{k}"),
                    f64::from(v),
                    "within 1..=1000000",
                ));
            }
        }
        Ok(())
    }
}

/// A controller's answer as it reached the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    /// The sample it answers.
    pub tick: u64,
    pub epoch: u64,
    pub command: Command,
    /// When it arrived, on the loop's clock [ns].
    pub arrived_ns: u64,
}

/// What the port tells the loop between ticks, and the epoch it runs in.
#[derive(Debug, Default)]
pub struct LoopControl {
    pub paused: bool,
    /// End the run before the next tick.
    pub stop: bool,
    epoch: u64,
    rearm: bool,
}

impl LoopControl {
    pub fn epoch(&self) -> u64 {
        self.epoch
    }
    /// The rig was replaced: a new epoch, nothing carried over; the loop arms again on the new
    /// rig's sample 0.
    pub fn new_epoch(&mut self) {
        self.epoch += 1;
        self.rearm = true;
    }
}

/// Why the loop ended early.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The physics failed at a tick. The run's report up to there comes with it: the loop
    /// published a `physics_error` event and a final status (invalid, with the reason) first.
    #[error("{error}")]
    Physics { error: IntegrationError, report: Box<RunReport> },
    #[error("not armed: {who} did not answer sample {tick} within {waited_s:.1} s")]
    NotArmed { who: String, tick: u64, waited_s: f64 },
    #[error("{0}")]
    Port(String),
}

/// The transport between the loop and the controller: it moves samples out and answers in, and
/// serves whatever else goes on between ticks (requests, slow outputs). It never paces.
pub trait Port {
    /// Who the loop waits for while arming, and where: for the error when nobody answers.
    fn expected(&self) -> String;
    /// Sends sample `obs.tick` (`repeat`: again, while it is waited for).
    fn send_sample(&mut self, obs: &Observation, epoch: u64, repeat: bool);
    /// The next answer to arrive, waiting for it until `until_ns` on the loop's clock; `None` once
    /// that time has come (at once when it has passed).
    fn next_answer(&mut self, until_ns: u64) -> Option<Answer>;
    /// Before each tick and while idle: requests that act on the rig (may replace it, then calling
    /// [`LoopControl::new_epoch`]), pause, stop.
    fn between_ticks(
        &mut self,
        _rig: &mut Rig,
        _ctl: &mut LoopControl,
        _status: &LoopStatus,
    ) -> Result<(), LoopError> {
        Ok(())
    }
    /// After each tick, once its sample is out: the slower outputs.
    fn after_tick(&mut self, _rig: &mut Rig, _ctl: &mut LoopControl, _status: &LoopStatus) {}
    /// Every `status_every_ticks`: the live status, with the timings since the last call.
    fn status(&mut self, _rig: &Rig, _status: &LoopStatus, _window: &Window) {}
    /// Whether the controller is known to be gone (its liveliness token withdrawn: it crashed,
    /// or the network between lost it). Asked while a lockstep or paced tick waits for its
    /// answer: the loop then stops waiting on the tick and arms again on the sample it waited
    /// for, bounded by the arm timeout. A port that cannot tell says `false`.
    fn controller_absent(&mut self) -> bool {
        false
    }
}

/// How a run goes.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub mode: LoopMode,
    /// Ticks to run; until the port stops the loop without it.
    pub ticks: Option<u64>,
    /// Paced: simulated seconds per wall second (1 = real time).
    pub speed: f64,
    /// Lockstep and paced: how long a tick waits for its due answer before running without it
    /// [ns].
    pub lockstep_timeout_ns: u64,
    /// How long arming waits for the first answer [ns].
    pub arm_timeout_ns: u64,
    /// How often an unanswered sample is sent again while it is waited for [ns].
    pub resend_ns: u64,
    /// A [`Port::status`] every this many ticks.
    pub status_every_ticks: u64,
    /// Keep every tick's execution time (benches; allocated once up front).
    pub keep_tet: bool,
}

impl RunOptions {
    pub fn new(mode: LoopMode, tick_rate_hz: f64) -> Self {
        Self {
            mode,
            ticks: None,
            speed: 1.0,
            lockstep_timeout_ns: 2_000_000_000,
            arm_timeout_ns: 30_000_000_000,
            resend_ns: 20_000_000,
            status_every_ticks: (tick_rate_hz / 10.0).round().max(1.0) as u64,
            keep_tet: false,
        }
    }
}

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

fn histogram() -> Histogram<u64> {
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
    started_ns: u64,
}

impl Window {
    fn new() -> Self {
        Self {
            tet_wall: histogram(),
            tet_cpu: histogram(),
            round_trip: histogram(),
            ticks: 0,
            wall_ns: 0,
            started_ns: 0,
        }
    }
    fn reset(&mut self, now_ns: u64) {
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

/// Events within the last second, for a per-second limit, in a fixed ring (no allocation once
/// built).
struct PerSecond {
    times_ns: Vec<u64>,
    head: usize,
    len: usize,
}

impl PerSecond {
    fn new(limit: u32) -> Self {
        Self { times_ns: vec![0; limit as usize + 1], head: 0, len: 0 }
    }
    /// Records an event at `t_ns`; true when more than the limit fell within the last second.
    fn record(&mut self, t_ns: u64) -> bool {
        let cap = self.times_ns.len();
        self.times_ns[self.head] = t_ns;
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
        // The oldest of limit + 1 events.
        self.len == cap && t_ns.saturating_sub(self.times_ns[self.head % cap]) < 1_000_000_000
    }
}

#[derive(Debug, Clone, Copy)]
enum Slot {
    Empty,
    Held { tick: u64, command: Command, arrived_ns: u64 },
    Used { tick: u64 },
    Missed,
}

/// The loop's state.
struct Runner {
    opts: RunOptions,
    delay: u64,
    command_wait_ns: u64,
    slots: [Slot; RING],
    published_ns: [u64; RING],
    /// The recent samples, to send again while one is waited for.
    obs_ring: [Observation; RING],
    /// The newest sample sent.
    published: u64,
    /// The lowest sample whose answer has not been judged yet.
    next_due: u64,
    last_applied_arrival_ns: u64,
    last_applied_tick: u64,
    status: LoopStatus,
    late_streak: u64,
    /// Late streaks by length (index: length, up to [`LONG_STREAK`]).
    streaks: [u64; LONG_STREAK as usize + 1],
    overrun_streak: u64,
    overruns_window: PerSecond,
    late_window: PerSecond,
    armed_at_ns: u64,
    /// The sample to arm on when the controller went away while a tick waited for its answer.
    rearm_on: Option<u64>,
    rtt: Histogram<u64>,
    tet_wall: Histogram<u64>,
    tet_cpu: Histogram<u64>,
    tet_physics: Histogram<u64>,
    tet_io: Histogram<u64>,
    wait: Histogram<u64>,
    share: Histogram<u64>,
    window: Window,
    report: RunReport,
}

impl Runner {
    fn insert(&mut self, a: Answer, epoch: u64) {
        if a.epoch != epoch {
            self.status.stale_commands += 1;
            return;
        }
        if a.tick > self.published {
            self.status.unpublished_commands += 1;
            return;
        }
        let i = (a.tick as usize) % RING;
        if a.tick < self.next_due {
            match self.slots[i] {
                Slot::Used { tick } if tick == a.tick => self.status.duplicate_commands += 1,
                _ => self.status.late_arrivals += 1,
            }
            return;
        }
        match self.slots[i] {
            Slot::Held { tick, .. } if tick == a.tick => self.status.duplicate_commands += 1,
            _ => {
                self.slots[i] = Slot::Held { tick: a.tick, command: a.command, arrived_ns: a.arrived_ns };
                let rt = a.arrived_ns.saturating_sub(self.published_ns[i]).max(1);
                let _ = self.rtt.record(rt);
                let _ = self.window.round_trip.record(rt);
            }
        }
    }

    fn held(&self, tick: u64) -> bool {
        matches!(self.slots[(tick as usize) % RING], Slot::Held { tick: t, .. } if t == tick)
    }

    /// Receives answers until `until_ns` or until sample `want`'s answer is in (when given).
    fn receive<P: Port>(&mut self, port: &mut P, until_ns: u64, want: Option<u64>, epoch: u64) {
        while !want.is_some_and(|w| self.held(w)) {
            match port.next_answer(until_ns) {
                Some(a) => self.insert(a, epoch),
                None => return,
            }
        }
    }

    fn publish<P: Port, C: Clock>(&mut self, port: &mut P, clock: &C, obs: &Observation, epoch: u64) {
        self.published = obs.tick;
        let i = (obs.tick as usize) % RING;
        self.slots[i] = Slot::Empty;
        self.published_ns[i] = clock.now_ns();
        port.send_sample(obs, epoch, false);
        // The stamp after sending: the round trip then starts when the sample is out.
        self.published_ns[i] = clock.now_ns();
    }

    /// Judges one more late answer or overrun (`what`) against the policy: `streak` of them in a
    /// row against `max_streak`, and whether more than `max_per_s` fell within the last second.
    fn judge(
        &mut self,
        rig: &mut Rig,
        what: &str,
        streak: u64,
        max_streak: u32,
        over_per_s: bool,
        max_per_s: u32,
    ) {
        if !self.status.valid {
            return;
        }
        if streak >= u64::from(max_streak) {
            self.invalidate(rig, format!("{streak} {what} in a row (limit {max_streak})"));
        } else if over_per_s {
            self.invalidate(rig, format!("more than {max_per_s} {what} within one second"));
        }
    }

    fn invalidate(&mut self, rig: &mut Rig, reason: String) {
        if self.status.valid {
            rig.events.push(RigEvent::RunInvalid { time_s: rig.time_s(), reason: reason.clone() });
            tracing::warn!("run invalid: {reason}");
            self.status.valid = false;
            self.status.invalid_reason = Some(reason);
        }
    }
}

/// Runs the rig behind `port`, paced as `opts.mode` says, on `clock`: the one loop of every mode
/// (see the module's documentation for the contract it keeps).
pub fn run<C: Clock, P: Port>(
    rig: &mut Rig,
    port: &mut P,
    clock: &C,
    opts: RunOptions,
) -> Result<RunReport, LoopError> {
    let period_ns = (1e9 / rig.cfg.tick_rate_hz).round() as u64;
    let cfg = &rig.cfg;
    let o = &cfg.overload;
    let mut r = Runner {
        delay: u64::from(cfg.command_delay_ticks.max(1)),
        command_wait_ns: (cfg.command_wait_s * 1e9).round() as u64,
        slots: [Slot::Empty; RING],
        published_ns: [0; RING],
        obs_ring: [Observation::default(); RING],
        published: rig.ticks(),
        next_due: rig.ticks(),
        last_applied_arrival_ns: 0,
        last_applied_tick: rig.ticks(),
        status: LoopStatus {
            mode: mode_name(opts.mode).into(),
            command_delay_ticks: cfg.command_delay_ticks,
            valid: true,
            ..Default::default()
        },
        late_streak: 0,
        streaks: [0; LONG_STREAK as usize + 1],
        overrun_streak: 0,
        overruns_window: PerSecond::new(o.max_overruns_per_s),
        late_window: PerSecond::new(o.max_late_per_s),
        armed_at_ns: 0,
        rearm_on: None,
        rtt: histogram(),
        tet_wall: histogram(),
        tet_cpu: histogram(),
        tet_physics: histogram(),
        tet_io: histogram(),
        wait: histogram(),
        share: histogram(),
        window: Window::new(),
        report: RunReport {
            tet_ns: Vec::with_capacity(if opts.keep_tet { opts.ticks.unwrap_or(0) as usize } else { 0 }),
            ..Default::default()
        },
        opts,
    };
    let policy = rig.cfg.overload.clone();
    let mode = r.opts.mode;
    let mut ctl = LoopControl::default();
    // The epoch the loop last armed in, and the arming under way: (started at, resend at).
    let mut arming: Option<(u64, u64)> = None;
    let mut done = 0u64;
    // Pacing: when the next tick may start [ns on the clock].
    let mut start_at = 0u64;
    let mut run_started_ns = 0u64;
    let mut sim_at_arming = rig.time_s();
    let mut wall_before_ns = 0u64;
    // While no tick runs (arming, paused), the status still goes out ten times a second.
    let mut idle_status_at = 0u64;
    let mut failure: Option<IntegrationError> = None;
    while r.opts.ticks.is_none_or(|n| done < n) {
        port.between_ticks(rig, &mut ctl, &r.status)?;
        if ctl.stop {
            break;
        }
        r.status.paused = ctl.paused;
        if ctl.paused || !r.status.armed {
            let now = clock.now_ns();
            if now >= idle_status_at {
                port.status(rig, &r.status, &r.window);
                idle_status_at = now + 100_000_000;
            }
        }
        if ctl.rearm {
            // A new rig: nothing carried over.
            ctl.rearm = false;
            if r.status.armed {
                wall_before_ns += clock.now_ns().saturating_sub(run_started_ns);
            }
            r.status.armed = false;
            arming = None;
            r.rearm_on = None;
            r.slots = [Slot::Empty; RING];
            (r.next_due, r.last_applied_tick) = (rig.ticks(), rig.ticks());
            // Nothing of the new rig is out yet: arming publishes its first sample afresh.
            r.published = u64::MAX;
            (r.late_streak, r.overrun_streak) = (0, 0);
        }
        if ctl.paused {
            if r.status.armed {
                // Paused time is neither run nor late.
                wall_before_ns += clock.now_ns().saturating_sub(run_started_ns);
                r.status.armed = false;
                // The answers in flight stay valid: resuming re-arms on the current sample.
            }
            arming = None;
            let now = clock.now_ns();
            clock.sleep_until_ns(now + 1_000_000);
            continue;
        }
        if !r.status.armed {
            let now = clock.now_ns();
            // After the controller went away mid-tick: the sample that tick waited for.
            let want = r.rearm_on.unwrap_or(rig.ticks());
            let obs =
                if want == rig.ticks() { *rig.observation() } else { r.obs_ring[(want as usize) % RING] };
            let (since, resend_at) = match arming {
                None => {
                    if r.status.armings > 0 && r.published != u64::MAX && r.published >= want {
                        // Resuming: the sample is out already; its answer may be in.
                        if !r.held(want) {
                            port.send_sample(&obs, ctl.epoch, true);
                        }
                    } else {
                        r.publish(port, clock, &obs, ctl.epoch);
                        r.obs_ring[(want as usize) % RING] = obs;
                    }
                    (now, now + r.opts.resend_ns)
                }
                Some(a) => a,
            };
            let until = resend_at.min(now + 1_000_000).min(since + r.opts.arm_timeout_ns);
            r.receive(port, until, Some(want), ctl.epoch);
            let now = clock.now_ns();
            if r.held(want) {
                rig.events.push(RigEvent::Armed { time_s: rig.time_s(), tick: want });
                r.status.armed = true;
                r.status.armings += 1;
                arming = None;
                if r.rearm_on.take().is_some() {
                    // Back after going away: the samples after `want` may never have reached the
                    // controller. Sent again in order, before any new one, so that it answers
                    // them in order (a controller answers a sample it has answered again).
                    for t in want + 1..=r.published {
                        if !r.held(t) {
                            port.send_sample(&r.obs_ring[(t as usize) % RING], ctl.epoch, true);
                        }
                    }
                }
                r.armed_at_ns = now;
                run_started_ns = now;
                start_at = now;
                sim_at_arming = rig.time_s() - r.status.simulated_s;
                r.last_applied_arrival_ns = now;
                r.last_applied_tick = rig.ticks();
                r.window.reset(now);
                continue;
            }
            if now.saturating_sub(since) >= r.opts.arm_timeout_ns {
                return Err(LoopError::NotArmed {
                    who: port.expected(),
                    tick: want,
                    waited_s: (now - since) as f64 / 1e9,
                });
            }
            let resend_at = if now >= resend_at {
                port.send_sample(&obs, ctl.epoch, true);
                now + r.opts.resend_ns
            } else {
                resend_at
            };
            arming = Some((since, resend_at));
            continue;
        }

        // Tick n: integrates to n·T and publishes sample n.
        let n = rig.ticks() + 1;
        match mode {
            LoopMode::Realtime | LoopMode::Paced => r.receive(port, start_at, None, ctl.epoch),
            LoopMode::Lockstep | LoopMode::Free => {}
        }
        let tick_start = clock.now_ns();
        let due = n.checked_sub(r.delay).filter(|&k| k >= r.next_due);
        let mut applied: Option<Command> = None;
        if let Some(k) = due {
            // Take what has arrived; then wait as the mode says.
            r.receive(port, tick_start, Some(k), ctl.epoch);
            let was_there = r.held(k);
            if !was_there {
                match mode {
                    LoopMode::Realtime => {
                        r.receive(port, tick_start + r.command_wait_ns, Some(k), ctl.epoch);
                    }
                    LoopMode::Lockstep | LoopMode::Paced => {
                        let end = tick_start + r.opts.lockstep_timeout_ns;
                        loop {
                            let now = clock.now_ns();
                            let resend = (now + r.opts.resend_ns).min(end);
                            r.receive(port, resend, Some(k), ctl.epoch);
                            if r.held(k) || clock.now_ns() >= end {
                                break;
                            }
                            if port.controller_absent() {
                                r.rearm_on = Some(k);
                                break;
                            }
                            // A sample the controller may have missed: the due one again.
                            let obs = r.obs_ring[(k as usize) % RING];
                            port.send_sample(&obs, ctl.epoch, true);
                        }
                    }
                    LoopMode::Free => {}
                }
            }
            if r.rearm_on.is_some() {
                // The controller went away: the tick does not run; the loop arms again on the
                // sample it waited for (time stands still in lockstep, as while paused).
                wall_before_ns += clock.now_ns().saturating_sub(run_started_ns);
                r.status.armed = false;
                arming = None;
                continue;
            }
            r.status.commands_due += 1;
            let i = (k as usize) % RING;
            match r.slots[i] {
                Slot::Held { tick, command, arrived_ns } if tick == k => {
                    r.slots[i] = Slot::Used { tick: k };
                    // A lost controller (the fault) reaches nothing: its silence goes on.
                    if !rig.controller_lost() {
                        applied = Some(command);
                        r.last_applied_arrival_ns = arrived_ns.max(r.armed_at_ns);
                        r.last_applied_tick = n;
                    }
                    r.status.last_answered_tick = k;
                    if was_there {
                        r.status.commands_on_time += 1;
                    } else {
                        r.status.commands_waited += 1;
                    }
                    if r.late_streak > 0 {
                        r.streaks[r.late_streak.min(LONG_STREAK) as usize] += 1;
                    }
                    r.late_streak = 0;
                }
                _ => {
                    r.slots[i] = Slot::Missed;
                    r.status.late_commands += 1;
                    r.late_streak += 1;
                    r.status.max_late_streak = r.status.max_late_streak.max(r.late_streak);
                    if mode == LoopMode::Realtime
                        && tick_start >= r.armed_at_ns + secs_ns(policy.startup_window_s)
                    {
                        let over = r.late_window.record(tick_start);
                        let (streak, max, per_s) =
                            (r.late_streak, policy.max_consecutive_late, policy.max_late_per_s);
                        r.judge(rig, "late commands", streak, max, over, per_s);
                    }
                }
            }
            r.next_due = k + 1;
        }
        let physics_start = clock.now_ns();
        let waited = physics_start.saturating_sub(tick_start);
        r.status.controller_wait_s += waited as f64 / 1e9;
        let _ = r.wait.record(waited.max(1));

        // The silence the watchdog judges.
        let silent_s = if applied.is_some() {
            0.0
        } else if mode == LoopMode::Realtime {
            physics_start.saturating_sub(r.last_applied_arrival_ns) as f64 / 1e9
        } else {
            (n - r.last_applied_tick) as f64 * period_ns as f64 / 1e9
        };
        let cpu0 = clock.cpu_ns();
        let obs = match rig.tick_timed(applied.as_ref(), silent_s).copied() {
            Ok(o) => o,
            Err(e) => {
                // Said on the network before the loop ends: the event, then a final status.
                let reason = format!("physics error at tick {n}: {e}");
                rig.events.push(RigEvent::PhysicsError {
                    time_s: rig.time_s(),
                    tick: n,
                    reason: reason.clone(),
                });
                r.status.valid = false;
                r.status.invalid_reason = Some(reason);
                port.after_tick(rig, &mut ctl, &r.status);
                port.status(rig, &r.status, &r.window);
                failure = Some(e);
                break;
            }
        };
        let cpu_physics = clock.cpu_ns().saturating_sub(cpu0);
        r.publish(port, clock, &obs, ctl.epoch);
        r.obs_ring[(obs.tick as usize) % RING] = obs;
        r.status.ticks += 1;
        r.status.simulated_s = rig.time_s() - sim_at_arming;
        port.after_tick(rig, &mut ctl, &r.status);
        done += 1;
        let end = clock.now_ns();
        let cpu = clock.cpu_ns().saturating_sub(cpu0);
        let tet = end.saturating_sub(physics_start);
        for (h, v) in [
            (&mut r.tet_wall, tet),
            (&mut r.window.tet_wall, tet),
            (&mut r.tet_cpu, cpu),
            (&mut r.window.tet_cpu, cpu),
            (&mut r.tet_physics, cpu_physics),
            (&mut r.tet_io, cpu.saturating_sub(cpu_physics)),
        ] {
            let _ = h.record(v.max(1));
        }
        if r.opts.keep_tet && r.report.tet_ns.len() < r.report.tet_ns.capacity() {
            r.report.tet_ns.push(tet);
        }
        let interval = end.saturating_sub(tick_start).max(1);
        let _ = r.share.record((waited * 100_000 / interval).max(1));
        r.window.ticks += 1;
        r.window.wall_ns = end.saturating_sub(r.window.started_ns);
        r.status.wall_s = (wall_before_ns + end.saturating_sub(run_started_ns)) as f64 / 1e9;

        // Pacing.
        match mode {
            LoopMode::Realtime => {
                start_at += period_ns;
                let now = clock.now_ns();
                if now > start_at {
                    r.status.overruns += 1;
                    if cpu > period_ns {
                        r.status.overruns_rig += 1;
                    } else {
                        r.status.overruns_machine += 1;
                    }
                    r.overrun_streak += 1;
                    r.status.max_overrun_streak = r.status.max_overrun_streak.max(r.overrun_streak);
                    r.status.max_lag_us = r.status.max_lag_us.max((now - start_at) as f64 / 1e3);
                    start_at = now;
                    if now >= r.armed_at_ns + secs_ns(policy.startup_window_s) {
                        let over = r.overruns_window.record(now);
                        let (streak, max, per_s) =
                            (r.overrun_streak, policy.max_consecutive_overruns, policy.max_overruns_per_s);
                        r.judge(rig, "overruns", streak, max, over, per_s);
                    }
                } else {
                    r.overrun_streak = 0;
                }
            }
            LoopMode::Paced => {
                let step = (period_ns as f64 / r.opts.speed).round() as u64;
                start_at = (start_at + step).max(clock.now_ns().saturating_sub(step));
            }
            LoopMode::Lockstep | LoopMode::Free => {}
        }
        if r.window.ticks >= r.opts.status_every_ticks {
            port.status(rig, &r.status, &r.window);
            r.window.reset(clock.now_ns());
        }
        if !r.status.valid && policy.on_invalid == InvalidAction::Stop {
            break;
        }
    }
    if r.late_streak > 0 {
        r.streaks[r.late_streak.min(LONG_STREAK) as usize] += 1;
    }
    let mut report = std::mem::take(&mut r.report);
    report.late_streaks = (1..=LONG_STREAK)
        .filter(|&l| r.streaks[l as usize] > 0)
        .map(|l| (l, r.streaks[l as usize]))
        .collect();
    report.realtime_factor = r.status.realtime_factor();
    report.achieved_rate_hz =
        if r.status.wall_s > 0.0 { r.status.ticks as f64 / r.status.wall_s } else { 0.0 };
    report.tet_wall = Percentiles::of(&r.tet_wall);
    report.tet_cpu = Percentiles::of(&r.tet_cpu);
    report.tet_cpu_physics = Percentiles::of(&r.tet_physics);
    report.tet_cpu_io = Percentiles::of(&r.tet_io);
    report.round_trip = Percentiles::of(&r.rtt);
    report.controller_wait = Percentiles::of(&r.wait);
    if !r.share.is_empty() {
        // Recorded in thousandths of a percent.
        report.controller_share_p50_pct = r.share.value_at_quantile(0.5) as f64 / 1000.0;
        report.controller_share_p99_pct = r.share.value_at_quantile(0.99) as f64 / 1000.0;
    }
    report.status = r.status;
    match failure {
        Some(error) => Err(LoopError::Physics { error, report: Box::new(report) }),
        None => Ok(report),
    }
}

fn secs_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

pub fn mode_name(m: LoopMode) -> &'static str {
    match m {
        LoopMode::Realtime => "realtime",
        LoopMode::Paced => "paced",
        LoopMode::Lockstep => "lockstep",
        LoopMode::Free => "free",
    }
}

/// An in-process controller as a port: it answers each sample the moment it is sent (a repeated
/// sample gets its first answer again), and `on_tick` sees the rig after every tick.
pub struct InProcess<'a, K, F, C> {
    pub controller: &'a mut K,
    pub on_tick: F,
    pub clock: &'a C,
    /// Answers not yet taken: at most one a sample in flight, so never more than the delay
    /// (the capacity is reserved up front; pushing never allocates).
    pending: std::collections::VecDeque<Answer>,
    last: Option<(u64, u64, Command)>,
}

impl<'a, K: Controller, F: FnMut(&mut Rig), C: Clock> InProcess<'a, K, F, C> {
    pub fn new(controller: &'a mut K, clock: &'a C, on_tick: F) -> Self {
        let pending = std::collections::VecDeque::with_capacity(RING);
        Self { controller, on_tick, clock, pending, last: None }
    }
}

impl<K: Controller, F: FnMut(&mut Rig), C: Clock> Port for InProcess<'_, K, F, C> {
    fn expected(&self) -> String {
        "the in-process controller".into()
    }
    fn send_sample(&mut self, obs: &Observation, epoch: u64, _repeat: bool) {
        let command = match self.last {
            Some((e, t, c)) if e == epoch && t == obs.tick => c,
            _ => {
                let c = self.controller.step(obs);
                self.last = Some((epoch, obs.tick, c));
                c
            }
        };
        if self.pending.len() < RING {
            self.pending.push_back(Answer {
                tick: obs.tick,
                epoch,
                command,
                arrived_ns: self.clock.now_ns(),
            });
        }
    }
    fn next_answer(&mut self, until_ns: u64) -> Option<Answer> {
        if let Some(a) = self.pending.pop_front() {
            return Some(a);
        }
        self.clock.sleep_until_ns(until_ns);
        None
    }
    fn after_tick(&mut self, rig: &mut Rig, _ctl: &mut LoopControl, _status: &LoopStatus) {
        (self.on_tick)(rig);
    }
}
