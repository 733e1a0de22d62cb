//! An in-process controller as a port, and the loop run with it ([`run_loop`]).

use super::super::clock::{self, Clock};
use super::super::controller::{self, Command, Controller, Observation};
use super::super::events::{EventSink, RigEvent};
use super::super::plant::Rig;
use super::super::settings::LoopMode;
use super::answers::RING;
use super::port::{Answer, LoopControl, LoopError, Port, RunOptions};
use super::stats::{LoopStatus, RunReport};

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
    /// The events said during the run.
    pub events: Vec<RigEvent>,
}

impl<'a, K: Controller, F: FnMut(&mut Rig), C: Clock> InProcess<'a, K, F, C> {
    pub fn new(controller: &'a mut K, clock: &'a C, on_tick: F) -> Self {
        let pending = std::collections::VecDeque::with_capacity(RING);
        Self { controller, on_tick, clock, pending, last: None, events: Vec::new() }
    }
}

impl<K, F, C> EventSink for InProcess<'_, K, F, C> {
    fn emit(&mut self, event: RigEvent) {
        self.events.push(event);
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

/// What an in-process run hands back: the loop's report and the events said during it.
#[derive(Debug, Clone, Default)]
pub struct InProcessRun {
    pub report: RunReport,
    pub events: Vec<RigEvent>,
}

/// Runs `ticks` ticks with an in-process controller through the one loop ([`super::run`]),
/// paced as `mode` says on `clock`; the controller answers each sample at once, so every mode
/// keeps the timing contract (the answer to sample k drives tick k + `rig.command_delay_ticks`).
/// `on_tick` sees the rig after every tick. Every tick's execution time is kept.
pub fn run_loop<C: clock::Clock, K: controller::Controller, F: FnMut(&mut Rig)>(
    rig: &mut Rig,
    controller: &mut K,
    clock: &C,
    mode: LoopMode,
    ticks: u64,
    on_tick: F,
) -> Result<InProcessRun, LoopError> {
    let mut port = InProcess::new(controller, clock, on_tick);
    let mut opts = RunOptions::new(mode, rig.cfg.tick_rate_hz);
    opts.ticks = Some(ticks);
    opts.keep_tet = true;
    let report = super::run(rig, &mut port, clock, opts)?;
    Ok(InProcessRun { report, events: port.events })
}
