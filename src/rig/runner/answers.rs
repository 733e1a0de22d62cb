//! The answer ring: each published sample's slot, the answers as they arrive (early ones held
//! until due, duplicates, strays and late arrivals counted), and the samples kept for re-sending.

use super::super::clock::Clock;
use super::super::controller::{Command, Observation};
use super::port::{Answer, Port};
use super::Runner;

/// Answer slots: more than the largest delay, so a slot is never reused while it may be due.
pub(super) const RING: usize = 64;

#[derive(Debug, Clone, Copy)]
pub(super) enum Slot {
    Empty,
    Held { tick: u64, command: Command, arrived_ns: u64 },
    Used { tick: u64 },
    Missed,
}

impl Runner {
    pub(super) fn insert(&mut self, a: Answer, epoch: u64) {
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

    pub(super) fn held(&self, tick: u64) -> bool {
        matches!(self.slots[(tick as usize) % RING], Slot::Held { tick: t, .. } if t == tick)
    }

    /// Receives answers until `until_ns` or until sample `want`'s answer is in (when given).
    pub(super) fn receive<P: Port>(&mut self, port: &mut P, until_ns: u64, want: Option<u64>, epoch: u64) {
        while !want.is_some_and(|w| self.held(w)) {
            match port.next_answer(until_ns) {
                Some(a) => self.insert(a, epoch),
                None => return,
            }
        }
    }

    pub(super) fn publish<P: Port, C: Clock>(
        &mut self,
        port: &mut P,
        clock: &C,
        obs: &Observation,
        epoch: u64,
    ) {
        self.published = obs.tick;
        let i = (obs.tick as usize) % RING;
        self.slots[i] = Slot::Empty;
        self.published_ns[i] = clock.now_ns();
        port.send_sample(obs, epoch, false);
        // The stamp after sending: the round trip then starts when the sample is out.
        self.published_ns[i] = clock.now_ns();
    }
}
