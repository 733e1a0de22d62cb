//! The ground truth a user scores fault detection against, and the state digest that tells two
//! trajectories apart.

use serde::Serialize;

use crate::model::flywheel::amb_axis;
use crate::sim::drop::Sample;

/// The full truth of one instant, for users scoring their fault detection.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GroundTruth {
    pub tick: u64,
    #[serde(flatten)]
    pub sample: Sample,
    /// True rotor displacement at the probes [µm], axis order of the probes.
    pub probe_true_um: [f64; amb_axis::COUNT],
    pub control_current_a: [f64; amb_axis::COUNT],
    pub coil_current_a: [[f64; 2]; amb_axis::COUNT],
    pub radial_contact: [bool; 2],
    pub axial_contact: bool,
    pub active_faults: u32,
    pub watchdog_fired: bool,
    pub motor_tripped: bool,
}

/// FNV-1a (64 bit) over the bits of a state vector, little-endian.
pub fn state_digest(y: &[f64]) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    for v in y {
        h.write(&v.to_bits().to_le_bytes());
    }
    h.finish()
}
