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

mod answers;
mod in_process;
mod overload;
mod port;
mod stats;

use hdrhistogram::Histogram;

use super::clock::Clock;
use super::controller::{Command, Observation};
use super::events::RigEvent;
use super::plant::Rig;
use super::settings::{InvalidAction, LoopMode};
use crate::sim::ode::IntegrationError;
use answers::{Slot, RING};
use overload::{Limit, PerSecond};
use stats::histogram;

pub use in_process::{run_loop, InProcess, InProcessRun};
pub use port::{Answer, LoopControl, LoopError, Port, RunOptions};
pub use stats::{percentile_us, LoopStatus, Percentiles, RunReport, Window, LONG_STREAK};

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
        late_window: PerSecond::new(o.late_per_s(cfg.tick_rate_hz)),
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
                            port.send_sample(&obs, ctl.epoch(), true);
                        }
                    } else {
                        r.publish(port, clock, &obs, ctl.epoch());
                        r.obs_ring[(want as usize) % RING] = obs;
                    }
                    (now, now + r.opts.resend_ns)
                }
                Some(a) => a,
            };
            let until = resend_at.min(now + 1_000_000).min(since.saturating_add(r.opts.arm_timeout_ns));
            r.receive(port, until, Some(want), ctl.epoch());
            let now = clock.now_ns();
            if r.held(want) {
                port.emit(RigEvent::Armed { time_s: rig.time_s(), tick: want });
                r.status.armed = true;
                r.status.armings += 1;
                arming = None;
                if r.rearm_on.take().is_some() {
                    // Back after going away: the samples after `want` may never have reached the
                    // controller. Sent again in order, before any new one, so that it answers
                    // them in order (a controller answers a sample it has answered again).
                    for t in want + 1..=r.published {
                        if !r.held(t) {
                            port.send_sample(&r.obs_ring[(t as usize) % RING], ctl.epoch(), true);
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
                port.send_sample(&obs, ctl.epoch(), true);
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
            LoopMode::Realtime | LoopMode::Paced => r.receive(port, start_at, None, ctl.epoch()),
            LoopMode::Lockstep | LoopMode::Free => {}
        }
        let tick_start = clock.now_ns();
        let due = n.checked_sub(r.delay).filter(|&k| k >= r.next_due);
        let mut applied: Option<Command> = None;
        if let Some(k) = due {
            // Take what has arrived; then wait as the mode says.
            r.receive(port, tick_start, Some(k), ctl.epoch());
            let was_there = r.held(k);
            if !was_there {
                match mode {
                    LoopMode::Realtime => {
                        r.receive(port, tick_start + r.command_wait_ns, Some(k), ctl.epoch());
                    }
                    LoopMode::Lockstep | LoopMode::Paced => {
                        let end = tick_start + r.opts.lockstep_timeout_ns;
                        loop {
                            let now = clock.now_ns();
                            let resend = (now + r.opts.resend_ns).min(end);
                            r.receive(port, resend, Some(k), ctl.epoch());
                            if r.held(k) || clock.now_ns() >= end {
                                break;
                            }
                            if port.controller_absent() {
                                r.rearm_on = Some(k);
                                break;
                            }
                            // A sample the controller may have missed: the due one again.
                            let obs = r.obs_ring[(k as usize) % RING];
                            port.send_sample(&obs, ctl.epoch(), true);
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
                    applied = Some(command);
                    r.last_applied_arrival_ns = arrived_ns.max(r.armed_at_ns);
                    r.last_applied_tick = n;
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
                        let limit = Limit {
                            in_a_row: policy.late_in_a_row(rig.cfg.tick_rate_hz),
                            per_s: policy.late_per_s(rig.cfg.tick_rate_hz),
                            held_s: Some(1.0 / rig.cfg.tick_rate_hz),
                        };
                        r.judge(rig.time_s(), port, "late commands", r.late_streak, over, limit);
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
        let obs = match rig.tick_timed(applied.as_ref(), silent_s, port).copied() {
            Ok(o) => o,
            Err(e) => {
                // Said on the network before the loop ends: the event, then a final status.
                let reason = format!("physics error at tick {n}: {e}");
                port.emit(RigEvent::PhysicsError { time_s: rig.time_s(), tick: n, reason: reason.clone() });
                r.status.valid = false;
                r.status.invalid_reason = Some(reason);
                port.after_tick(rig, &mut ctl, &r.status);
                port.status(rig, &r.status, &r.window);
                failure = Some(e);
                break;
            }
        };
        let cpu_physics = clock.cpu_ns().saturating_sub(cpu0);
        r.publish(port, clock, &obs, ctl.epoch());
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
                        let limit = Limit {
                            in_a_row: policy.max_consecutive_overruns,
                            per_s: policy.max_overruns_per_s,
                            held_s: None,
                        };
                        r.judge(rig.time_s(), port, "overruns", r.overrun_streak, over, limit);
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
