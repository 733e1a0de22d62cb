//! The test sines added to the controller's probe input (ISO 14839-3's sensitivity test): per
//! axis a fixed set of slots, so adding them to a sample allocates nothing.
//!
//! A sine is in volts at the controller's input, added after the sensor model: it is neither
//! quantised nor clipped, a dropped-out probe's NaN stays NaN, and the ground truth knows nothing
//! of it. Its phase is referenced to rig time 0, so a sample's time alone fixes its value.

use crate::model::flywheel::amb_axis;

use super::super::faults::MAX_EXCITATIONS_PER_AXIS;

/// One sine on an axis: the fault that set it, its frequency and its amplitude at the
/// controller's input.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sine {
    id: u32,
    frequency_hz: f64,
    amplitude_v: f64,
}

/// The sines of every axis, in [`amb_axis`] order.
#[derive(Debug, Clone, Default)]
pub(super) struct Excitations {
    axes: [[Option<Sine>; MAX_EXCITATIONS_PER_AXIS]; amb_axis::COUNT],
}

impl Excitations {
    /// Adds fault `id`'s sine to `axis`; false when the axis has no free slot (the fault table
    /// admits no more than there are slots, so the rig never meets it).
    pub(super) fn add(&mut self, axis: usize, id: u32, frequency_hz: f64, amplitude_v: f64) -> bool {
        match self.axes[axis].iter_mut().find(|s| s.is_none()) {
            Some(slot) => {
                *slot = Some(Sine { id, frequency_hz, amplitude_v });
                true
            }
            None => false,
        }
    }

    /// Removes fault `id`'s sine, wherever it is.
    pub(super) fn remove(&mut self, id: u32) {
        for slot in self.axes.iter_mut().flatten() {
            if slot.is_some_and(|s| s.id == id) {
                *slot = None;
            }
        }
    }

    /// Adds every axis' sines at rig time `t_s` to `probe_v` [V].
    pub(super) fn add_to(&self, probe_v: &mut [f64; amb_axis::COUNT], t_s: f64) {
        for (v, sines) in probe_v.iter_mut().zip(&self.axes) {
            for s in sines.iter().flatten() {
                *v += s.amplitude_v * (std::f64::consts::TAU * s.frequency_hz * t_s).sin();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::sensors::ProbeId;
    use std::f64::consts::TAU;

    #[test]
    fn sines_on_one_axis_add_and_leave_the_others_alone() {
        let mut e = Excitations::default();
        assert!(e.add(amb_axis::TOP_X, 1, 250.0, 0.04));
        assert!(e.add(amb_axis::TOP_X, 2, 90.0, 0.01));
        let t = 0.0123;
        let mut v = [1.0, 2.0, 3.0, f64::NAN, 5.0];
        e.add_to(&mut v, t);
        let want = 1.0 + 0.04 * (TAU * 250.0 * t).sin() + 0.01 * (TAU * 90.0 * t).sin();
        assert!((v[amb_axis::TOP_X] - want).abs() < 1e-15, "{v:?}");
        assert_eq!(&v[1..3], &[2.0, 3.0]);
        assert!(v[3].is_nan(), "a dropped-out probe stays NaN");
        assert_eq!(v[4], 5.0);
        e.remove(1);
        let mut v = [0.0; 5];
        e.add_to(&mut v, t);
        assert!((v[amb_axis::TOP_X] - 0.01 * (TAU * 90.0 * t).sin()).abs() < 1e-15);
    }

    #[test]
    fn an_axis_holds_a_fixed_number_of_sines() {
        let mut e = Excitations::default();
        for id in 1..=MAX_EXCITATIONS_PER_AXIS as u32 {
            assert!(e.add(amb_axis::AXIAL, id, 10.0 * f64::from(id), 1e-3));
        }
        assert!(!e.add(amb_axis::AXIAL, 99, 7.0, 1e-3));
        assert!(e.add(amb_axis::BOTTOM_Y, 99, 7.0, 1e-3), "another axis has its own slots");
        e.remove(2);
        assert!(e.add(amb_axis::AXIAL, 100, 7.0, 1e-3), "a cleared sine frees its slot");
    }

    #[test]
    fn the_probes_order_is_the_bearing_axes_order() {
        let axes =
            [amb_axis::TOP_X, amb_axis::TOP_Y, amb_axis::BOTTOM_X, amb_axis::BOTTOM_Y, amb_axis::AXIAL];
        for (p, k) in ProbeId::ALL.into_iter().zip(axes) {
            assert_eq!(p.index(), k, "{p:?}");
        }
    }
}
