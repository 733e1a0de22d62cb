//! An in-process controller as a port, and the loop run with it ([`run_loop`]).

use serde::Serialize;

use super::super::clock::{self, Clock};
use super::super::controller::{self, Command, Controller, Observation};
use super::super::plant::Rig;
use super::super::settings::LoopMode;
use super::answers::RING;
use super::port::{Answer, LoopControl, LoopError, Port, RunOptions};
use super::stats::{percentile_us, LoopStatus, RunReport};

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

/// Timing of an in-process loop's ticks (task execution time per tick, as real-time targets
/// record it).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopStats {
    pub ticks: u64,
    pub overruns: u64,
    /// How far the loop fell behind the wall clock at worst [µs] (realtime mode).
    pub max_lag_us: f64,
    #[serde(skip)]
    pub tet_ns: Vec<u64>,
    /// Everything the loop counted.
    #[serde(skip)]
    pub report: RunReport,
}

impl LoopStats {
    /// Percentile of the task execution time [µs].
    pub fn tet_percentile_us(&self, q: f64) -> f64 {
        percentile_us(&self.tet_ns, q)
    }
}

/// Runs `ticks` ticks with an in-process controller through the one loop ([`super::run`]),
/// paced as `mode` says on `clock`; the controller answers each sample at once, so every mode
/// keeps the timing contract (the answer to sample k drives tick k + `rig.command_delay_ticks`).
/// `on_tick` sees the rig after every tick.
pub fn run_loop<C: clock::Clock, K: controller::Controller, F: FnMut(&mut Rig)>(
    rig: &mut Rig,
    controller: &mut K,
    clock: &C,
    mode: LoopMode,
    ticks: u64,
    on_tick: F,
) -> Result<LoopStats, LoopError> {
    let mut port = InProcess::new(controller, clock, on_tick);
    let mut opts = RunOptions::new(mode, rig.cfg.tick_rate_hz);
    opts.ticks = Some(ticks);
    opts.keep_tet = true;
    let mut report = super::run(rig, &mut port, clock, opts)?;
    Ok(LoopStats {
        ticks: report.status.ticks,
        overruns: report.status.overruns,
        max_lag_us: report.status.max_lag_us,
        tet_ns: std::mem::take(&mut report.tet_ns),
        report: RunReport { tet_ns: Vec::new(), ..report },
    })
}
