//! What each fault does to the plant, and undoes when cleared.

use crate::model::amb::{self, AmplifierMode};
use crate::model::flywheel::amb_axis;
use crate::sim::pis::PiTracker;

use super::super::events::{EventSink, RigEvent};
use super::super::faults::{self, Fault, FaultRefused, MbFailure, MbSelect};
use super::Rig;

impl Rig {
    /// Registers a fault (now or at `at_s`); returns its id, or why this rig refuses it (an
    /// excitation at or above its Nyquist frequency, or one more than an axis sums).
    pub fn inject(
        &mut self,
        fault: Fault,
        at_s: Option<f64>,
        events: &mut dyn EventSink,
    ) -> Result<u32, FaultRefused> {
        self.faults.admit(&fault, self.cfg.tick_rate_hz)?;
        let now = self.time_s();
        let id = self.faults.inject(fault, at_s, now);
        let at = at_s.unwrap_or(now).max(now);
        events.emit(RigEvent::FaultInjected { time_s: now, id, at_s: at, fault });
        Ok(id)
    }

    /// Clears fault `id`: its effect ends at once.
    pub fn clear_fault(&mut self, id: u32, events: &mut dyn EventSink) -> bool {
        match self.faults.clear(id) {
            Some(e) => {
                self.undo(e.id, &e.fault);
                events.emit(RigEvent::FaultCleared { time_s: self.time_s(), id });
                true
            }
            None => false,
        }
    }

    pub fn clear_all_faults(&mut self, events: &mut dyn EventSink) {
        let mut out = Vec::new();
        self.faults.clear_all(&mut out);
        for e in out {
            self.undo(e.id, &e.fault);
            events.emit(RigEvent::FaultCleared { time_s: self.time_s(), id: e.id });
        }
    }

    fn axes(which: MbSelect) -> &'static [usize] {
        match which {
            MbSelect::Top => &[amb_axis::TOP_X, amb_axis::TOP_Y],
            MbSelect::Bottom => &[amb_axis::BOTTOM_X, amb_axis::BOTTOM_Y],
            MbSelect::Axial => &[amb_axis::AXIAL],
            MbSelect::All => &[0, 1, 2, 3, 4],
        }
    }

    pub(super) fn apply(&mut self, id: u32, fault: &Fault, events: &mut dyn EventSink) {
        let t = self.time_s();
        match *fault {
            Fault::MagneticBearing { which, failure } => {
                let mode = match failure {
                    MbFailure::PowerLoss => AmplifierMode::PowerLoss,
                    MbFailure::Trip => AmplifierMode::Tripped,
                    MbFailure::Stuck { voltage_v } => AmplifierMode::Stuck { voltage_v },
                };
                for &k in Self::axes(which) {
                    self.amp_fault[k] = Some(mode);
                }
                if self.bearing_failed_at.is_none() {
                    self.bearing_failed_at = Some(t);
                    self.drop_tracker =
                        Some(PiTracker::new(&self.model, self.run_end_s, self.whirl_window_s));
                }
                if self.cfg.motor.trip_on_bearing_failure && !self.motor_tripped {
                    self.motor_tripped = true;
                    events.emit(RigEvent::MotorTripped { time_s: t });
                }
            }
            Fault::SideLoad { bearing, axis, force_n } => {
                let k = Self::axes(bearing.select())[axis.index()];
                let ki = amb::linearised(&self.cfg.amb.radial).current_stiffness_n_per_a;
                self.side_load_a[k] += force_n / ki;
            }
            Fault::Sensor { channel, fault } => {
                // The spec parser only builds faults the channel accepts; a mismatch is ignored.
                let _ = self.sensors.set_fault(channel, fault);
            }
            Fault::Unbalance { body, eccentricity_m, phase_deg } => {
                self.model.set_unbalance(matches!(body, faults::Body::Flywheel), eccentricity_m, phase_deg);
            }
            Fault::ControllerLoss => self.controller_lost = true,
            Fault::Excitation { axis, frequency_hz, amplitude_m } => {
                let s = &self.cfg.sensors;
                let probe = s.probe(axis.index());
                let amplitude_v = probe.sensitivity_v_per_m * amplitude_m;
                // `inject` admitted it, so its axis has a free slot.
                let _ = self.excitation.add(axis.index(), id, frequency_hz, amplitude_v);
            }
        }
    }

    fn undo(&mut self, id: u32, fault: &Fault) {
        match *fault {
            Fault::MagneticBearing { which, .. } => {
                for &k in Self::axes(which) {
                    self.amp_fault[k] = None;
                }
            }
            Fault::SideLoad { bearing, axis, force_n } => {
                let k = Self::axes(bearing.select())[axis.index()];
                let ki = amb::linearised(&self.cfg.amb.radial).current_stiffness_n_per_a;
                self.side_load_a[k] -= force_n / ki;
            }
            Fault::Sensor { channel, .. } => self.sensors.clear_fault(channel),
            Fault::Unbalance { body, .. } => {
                self.model.restore_unbalance(matches!(body, faults::Body::Flywheel))
            }
            Fault::ControllerLoss => self.controller_lost = false,
            Fault::Excitation { .. } => self.excitation.remove(id),
        }
    }
}
