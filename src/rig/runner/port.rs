//! What the loop and a transport say to each other: the [`Port`] trait, an answer as it reached
//! the loop, the requests between ticks ([`LoopControl`]), the run's options and its errors.

use super::super::controller::{Command, Observation};
use super::super::events::EventSink;
use super::super::plant::Rig;
use super::super::settings::LoopMode;
use super::stats::{LoopStatus, RunReport, Window};
use crate::sim::ode::IntegrationError;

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
    pub(super) rearm: bool,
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
    #[error("not armed: {who} did not answer sample {tick} within {waited_s:.1} s{}", not_armed_hint(*.tick))]
    NotArmed { who: String, tick: u64, waited_s: f64 },
    #[error("{0}")]
    Port(String),
}

/// The transport between the loop and the controller: it moves samples out and answers in, and
/// serves whatever else goes on between ticks (requests, slow outputs), and is where the rig and
/// the loop say their events. It never paces.
pub trait Port: EventSink {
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
    /// How long arming waits for the first answer [ns]; `u64::MAX`: without limit (a rig that
    /// waits for work).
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

/// What to do next when arming failed: at sample 0 nobody answered at all; later, the controller
/// answered up to there and went away.
fn not_armed_hint(tick: u64) -> &'static str {
    if tick == 0 {
        ""
    } else {
        " after answering up to there: in lockstep and paced a run needs its controller to the last \
         tick (answer until the rig's token alive/rig goes), or serve --on-controller-lost watchdog \
         runs on without it"
    }
}

#[cfg(test)]
mod tests {
    use super::LoopError;

    #[test]
    fn a_failed_arming_says_whether_the_controller_never_came_or_left_mid_run() {
        let e =
            |tick| LoopError::NotArmed { who: "controller `py`".into(), tick, waited_s: 30.0 }.to_string();
        assert_eq!(e(0), "not armed: controller `py` did not answer sample 0 within 30.0 s");
        let left = e(2128);
        assert!(left.starts_with("not armed: controller `py` did not answer sample 2128 within 30.0 s after"));
        assert!(left.contains("alive/rig") && left.contains("--on-controller-lost watchdog"), "{left}");
    }
}
