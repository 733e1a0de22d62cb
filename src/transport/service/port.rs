//! The loop's side of the network ([`ZenohPort`]): samples out, answers in, the pacing of
//! requests between ticks, status and events.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError};
use std::sync::Arc;
use std::time::Duration;

use zenoh::Wait;

use super::options::{OnControllerLost, ServiceOptions};
use super::report::{Orbit, ServiceReport};
use super::shared;
use super::shared::{header, wall_ns, Out, Request, Shared};
use crate::rig::clock::{Clock, RealClock};
use crate::rig::controller::Observation;
use crate::rig::runner::{Answer, LoopControl, LoopError, LoopStatus, Percentiles, Port, RunReport, Window};
use crate::rig::{EventSink, GroundTruth, LoopMode, Rig, RigConfig, RigEvent};
use crate::rig_params::RigParams;
use crate::transport::codec::Wire;
use crate::transport::{codec, pb};

/// The loop's side of the network (on the loop thread only): it moves samples out and answers
/// in, serves requests between ticks and publishes the slower outputs.
pub(super) struct ZenohPort {
    pub(super) expected: String,
    /// The key commands come on.
    pub(super) command_key: String,
    pub(super) params: RigParams,
    pub(super) cfg: RigConfig,
    pub(super) opts: ServiceOptions,
    pub(super) clock: RealClock,
    pub(super) shared: Arc<Shared>,
    pub(super) answers: Receiver<Answer>,
    pub(super) req_rx: Receiver<Request>,
    pub(super) out_tx: SyncSender<Out>,
    pub(super) rejected_req: Arc<AtomicU64>,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) fast: zenoh::pubsub::Publisher<'static>,
    /// The UDP link's sending end, when the fast path runs over it.
    pub(super) udp: Option<super::udp::UdpOut>,
    pub(super) buf: Vec<u8>,
    pub(super) dropped: u64,
    /// The events said and not yet published, and every event published (for `events.json`).
    pub(super) events: EventQueue,
    pub(super) truth: Vec<GroundTruth>,
    /// Pause once the rig reaches this tick (a soak episode's end).
    pub(super) pause_at: Option<u64>,
    pub(super) epoch: u64,
    pub(super) fault_requests: u64,
    pub(super) control_requests: u64,
    /// Since when (wall clock, tick) the driving controller's token has been gone.
    pub(super) absent_since: Option<(std::time::Instant, u64)>,
    pub(super) controller_absences: u64,
    pub(super) controller_absent_s: f64,
    /// The campaign holding the rig, if one does.
    pub(super) lease: super::requests::LeaseBook,
}

/// The port's events: said into `pending` (by the rig, the loop and the port), published in
/// order between ticks and kept in `log`.
#[derive(Debug, Default)]
pub(super) struct EventQueue {
    pending: Vec<RigEvent>,
    pub(super) log: Vec<RigEvent>,
}

impl EventSink for EventQueue {
    fn emit(&mut self, event: RigEvent) {
        self.pending.push(event);
    }
}

impl EventSink for ZenohPort {
    fn emit(&mut self, event: RigEvent) {
        self.events.emit(event);
    }
}

impl ZenohPort {
    pub(super) fn send(&mut self, m: Out) {
        // Counted before it goes: the outbox may take it at once.
        self.shared.outbox_depth.fetch_add(1, Ordering::Relaxed);
        if self.out_tx.try_send(m).is_err() {
            self.shared.outbox_depth.fetch_sub(1, Ordering::Relaxed);
            self.dropped += 1;
        }
    }

    pub(super) fn header(&self, tick: u64, time_s: f64) -> Option<pb::Header> {
        header(&self.opts.rig_id, tick, time_s, self.epoch)
    }

    /// The driving controller's token went or came back: said in an event (and the log).
    fn presence(&mut self, rig: &Rig) {
        if !self.shared.presence_changed.swap(false, Ordering::Acquire) {
            return;
        }
        let id = self.opts.controller_id.clone();
        let tick = rig.ticks();
        match self.shared.driving_presence.load(Ordering::Acquire) {
            shared::GONE if self.absent_since.is_none() => {
                self.absent_since = Some((std::time::Instant::now(), tick));
                self.controller_absences += 1;
                let waits = matches!(self.opts.mode, LoopMode::Lockstep | LoopMode::Paced)
                    && self.opts.on_controller_lost == OnControllerLost::Wait;
                tracing::warn!(
                    "controller `{id}` is gone (its liveliness token was withdrawn) at tick {tick}: {}",
                    if waits { "the rig waits for it" } else { "the watchdog policy decides" }
                );
                let policy = if waits { "wait" } else { "watchdog" };
                let epoch = self.epoch;
                self.emit(RigEvent::ControllerLost { controller_id: id, tick, epoch, policy: policy.into() });
            }
            shared::PRESENT => {
                if let Some((since, lost_tick)) = self.absent_since.take() {
                    let absent_s = since.elapsed().as_secs_f64();
                    self.controller_absent_s += absent_s;
                    tracing::info!("controller `{id}` is back after {absent_s:.3} s");
                    let epoch = self.epoch;
                    self.emit(RigEvent::ControllerBack {
                        controller_id: id,
                        tick,
                        epoch,
                        lost_at_tick: lost_tick,
                        absent_s,
                    });
                }
            }
            _ => {}
        }
    }

    /// Truth (decimated), due thermocouples and new events.
    pub(super) fn slow_outputs(&mut self, rig: &mut Rig, tick: u64) {
        let t = rig.time_s();
        if tick % self.cfg.ground_truth_decimation.max(1) as u64 == 0 {
            let g = rig.ground_truth();
            let ids = rig.active_fault_ids().collect();
            let m = codec::ground_truth(self.header(tick, t), &g, ids);
            if self.opts.keep_truth {
                self.truth.push(g);
            }
            self.send(Out::Truth(m.to_wire()));
        }
        let due = rig.sample_due_thermocouples(t);
        if due.iter().any(Option::is_some) {
            let m = pb::ThermocoupleSample {
                header: self.header(tick, t),
                temperature_c: due.iter().map(|r| r.map_or(f64::NAN, |r| r.temp_c)).collect(),
                valid: due.iter().map(|r| r.is_some_and(|r| r.valid)).collect(),
            };
            self.send(Out::Thermocouple(m.to_wire()));
        }
        self.events(rig, tick);
    }

    /// The rig's events not yet published, the foreign controllers not yet announced, and the
    /// driving controller's coming and going.
    pub(super) fn events(&mut self, rig: &Rig, tick: u64) {
        self.presence(rig);
        // The loop never waits on the callbacks' lock: a sender waiting to be announced is looked
        // for only when flagged, and a busy lock leaves it for the next tick.
        let mut new_ids = Vec::new();
        if self.shared.foreign_pending.swap(false, Ordering::Acquire) {
            match self.shared.foreign_ids.try_lock() {
                Ok(mut l) => new_ids = std::mem::take(&mut l.unannounced),
                Err(_) => self.shared.foreign_pending.store(true, Ordering::Release),
            }
        }
        for id in new_ids {
            tracing::warn!(
                "commands from controller `{id}` refused: the rig drives from `{}`",
                self.opts.controller_id
            );
            let driving_controller_id = self.opts.controller_id.clone();
            let epoch = self.epoch;
            self.emit(RigEvent::ForeignController { controller_id: id, driving_controller_id, tick, epoch });
        }
        self.publish_events(rig, tick);
    }

    /// Publishes the events said since the last call, in order, stamped with tick `tick`.
    pub(super) fn publish_events(&mut self, rig: &Rig, tick: u64) {
        if self.events.pending.is_empty() {
            return;
        }
        // Taken out to publish, and put back empty with its capacity, so saying an event later
        // reuses the buffer.
        let mut pending = std::mem::take(&mut self.events.pending);
        for e in &pending {
            let m = codec::event(self.header(tick, rig.time_s()), e);
            self.send(Out::Event(m.to_wire()));
        }
        self.events.log.append(&mut pending);
        self.events.pending = pending;
    }

    /// Refusals counted on both sides of the command queue: (rejected messages, foreign, stale,
    /// unpublished, dropped).
    pub(super) fn counts(&self, st: &LoopStatus) -> [u64; 5] {
        let sh = &self.shared;
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        [
            load(&sh.rejected) + load(&self.rejected_req),
            load(&sh.foreign),
            st.stale_commands + load(&sh.stale),
            st.unpublished_commands + load(&sh.unpublished),
            self.dropped + load(&sh.dropped),
        ]
    }

    /// The final report: the loop's counts and timings, the port's, and the rig's outcome.
    pub(super) fn report(&self, rig: &Rig, mut run: RunReport, warnings: Vec<String>) -> ServiceReport {
        let [rejected, foreign, stale, unpublished, dropped] = self.counts(&run.status);
        (run.status.stale_commands, run.status.unpublished_commands) = (stale, unpublished);
        let [top, bottom] = rig.levitated_max_orbit_m().map(|m| m * 1e6);
        let tet = run.tet_wall;
        ServiceReport {
            tick_rate_hz: self.cfg.tick_rate_hz,
            wall_time_s: run.status.wall_s,
            missed_commands: run.status.late_commands,
            rejected_messages: rejected,
            rejected_commands: rig.rejected_commands(),
            foreign_commands: foreign,
            foreign_commands_by_id: self
                .shared
                .foreign_ids
                .lock()
                .map(|l| l.by_id.clone())
                .unwrap_or_default(),
            dropped_outputs: dropped,
            fault_requests: self.fault_requests,
            control_requests: self.control_requests,
            watchdog_events: self.events.log.iter().filter(|e| matches!(e, RigEvent::Watchdog { .. })).count()
                as u64,
            controller_absences: self.controller_absences,
            controller_absent_s: self.controller_absent_s
                + self.absent_since.map_or(0.0, |(t, _)| t.elapsed().as_secs_f64()),
            link_outages: 0,
            link_outage_s: 0.0,
            first_contact_s: rig.first_contact_s(),
            bearing_failed_at_s: rig.bearing_failed_at_s(),
            levitated_max_orbit_um: Orbit { top, bottom },
            tet_p50_us: tet.p50_us,
            tet_p99_us: tet.p99_us,
            tet_max_us: tet.max_us,
            warnings,
            run,
        }
    }
}

impl ZenohPort {
    /// An answer out of the loop's queue.
    fn took(&self, a: Answer) -> Answer {
        self.shared.answer_depth.fetch_sub(1, Ordering::Relaxed);
        a
    }
}

impl Port for ZenohPort {
    fn expected(&self) -> String {
        self.expected.clone()
    }

    fn controller_absent(&mut self) -> bool {
        self.opts.on_controller_lost == OnControllerLost::Wait
            && self.shared.driving_presence.load(Ordering::Acquire) == shared::GONE
    }

    fn send_sample(&mut self, obs: &Observation, epoch: u64, repeat: bool) {
        // Published before it goes out: its answer may come back before the send returns. Over
        // UDP the datagram goes first (the controller waits for it); zenoh carries the sample
        // too, for the recorder and the viewers.
        self.shared.published.fetch_max(obs.tick, Ordering::AcqRel);
        if let Some(u) = &mut self.udp {
            u.send(obs, epoch, repeat);
        }
        let mut sample = codec::fast_sample(&self.opts.rig_id, wall_ns(), obs, obs.keyphasor);
        if let Some(h) = sample.header.as_mut() {
            h.epoch = epoch;
        }
        codec::encode_into(&sample, &mut self.buf);
        let _ = self.fast.put(self.buf.clone()).wait();
    }

    fn next_answer(&mut self, until_ns: u64) -> Option<Answer> {
        if let Some(u) = self.udp.as_mut().filter(|u| u.polls()) {
            // The real-time loop over UDP: the socket read until the answer or the deadline.
            loop {
                u.drain();
                if let Ok(a) = self.answers.try_recv() {
                    return Some(self.took(a));
                }
                if self.clock.now_ns() >= until_ns {
                    return None;
                }
                std::hint::spin_loop();
            }
        }
        loop {
            match self.answers.try_recv() {
                Ok(a) => return Some(self.took(a)),
                Err(TryRecvError::Disconnected) => {
                    self.clock.sleep_until_ns(until_ns);
                    return None;
                }
                Err(TryRecvError::Empty) => {}
            }
            let now = self.clock.now_ns();
            if now >= until_ns {
                return None;
            }
            // The OS wait while more than its wake-up slack remains (an answer ends it at once),
            // then yielding to the deadline.
            let left = until_ns - now;
            let slack = self.opts.poll_slack.as_nanos() as u64;
            if left > slack {
                match self.answers.recv_timeout(Duration::from_nanos(left - slack)) {
                    Ok(a) => return Some(self.took(a)),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => {
                        self.clock.sleep_until_ns(until_ns);
                        return None;
                    }
                }
            } else {
                std::thread::yield_now();
            }
        }
    }

    fn between_ticks(
        &mut self,
        rig: &mut Rig,
        ctl: &mut LoopControl,
        _status: &LoopStatus,
    ) -> Result<(), LoopError> {
        if self.stop.load(Ordering::Relaxed) {
            ctl.stop = true;
        }
        // A polled UDP link is read between ticks too, so what comes while the loop is idle or
        // paused is judged and counted as it would be by a receiving thread.
        if let Some(u) = &mut self.udp {
            u.drain();
        }
        // What was said before the requests goes out in its own epoch.
        self.publish_events(rig, rig.ticks());
        // Requests take effect at the next tick's start.
        while let Ok(r) = self.req_rx.try_recv() {
            self.handle(rig, ctl, r).map_err(|e| LoopError::Port(e.to_string()))?;
        }
        // Events of the arming and of requests, published while no tick runs too.
        self.events(rig, rig.ticks());
        Ok(())
    }

    fn after_tick(&mut self, rig: &mut Rig, ctl: &mut LoopControl, _status: &LoopStatus) {
        let tick = rig.ticks();
        self.slow_outputs(rig, tick);
        if self.pause_at.is_some_and(|n| tick >= n) {
            ctl.paused = true;
            self.pause_at = None;
            // Announced, so a soak runner waits on the event instead of polling; published now,
            // in this epoch, before any request between ticks can start another.
            let epoch = self.epoch;
            self.emit(RigEvent::Paused { tick, epoch });
            self.publish_events(rig, tick);
        }
    }

    fn status(&mut self, rig: &Rig, st: &LoopStatus, w: &Window) {
        let [wall, cpu, rtt] = [&w.tet_wall, &w.tet_cpu, &w.round_trip].map(Percentiles::of);
        let [rejected, foreign, stale, _, dropped] = self.counts(st);
        let (lease_holder, lease_expires_in_s) = self
            .lease
            .current(self.clock.now_ns())
            .map_or((String::new(), 0.0), |(holder, left_s)| (holder.to_string(), left_s));
        let m = pb::RigStatus {
            header: self.header(rig.ticks(), rig.time_s()),
            overruns: st.overruns,
            tet_p50_us: wall.p50_us,
            tet_p99_us: wall.p99_us,
            tet_max_us: wall.max_us,
            round_trip_p50_us: rtt.p50_us,
            round_trip_p99_us: rtt.p99_us,
            rejected_messages: rejected,
            rejected_commands: rig.rejected_commands(),
            watchdog_fired: rig.watchdog_fired(),
            active_fault_ids: rig.active_fault_ids().collect(),
            overruns_rig: st.overruns_rig,
            overruns_machine: st.overruns_machine,
            achieved_rate_hz: w.rate_hz(),
            round_trip_p999_us: rtt.p999_us,
            round_trip_max_us: rtt.max_us,
            tet_cpu_p50_us: cpu.p50_us,
            tet_cpu_p99_us: cpu.p99_us,
            missed_commands: st.late_commands,
            duplicate_commands: st.duplicate_commands,
            stale_commands: stale,
            dropped_outputs: dropped,
            paused: st.paused,
            mode: st.mode.clone(),
            armed: st.armed,
            valid: st.valid,
            invalid_reason: st.invalid_reason.clone().unwrap_or_default(),
            command_delay_ticks: st.command_delay_ticks,
            late_commands: st.late_commands,
            realtime_factor: st.realtime_factor(),
            foreign_commands: foreign,
            controller_id: self.opts.controller_id.clone(),
            foreign_controller_seen: foreign > 0,
            outbox_depth: self.shared.outbox_depth.load(Ordering::Relaxed),
            answer_queue_depth: self.shared.answer_depth.load(Ordering::Relaxed),
            lease_holder,
            lease_expires_in_s,
        };
        self.send(Out::Status(m.to_wire()));
    }
}
